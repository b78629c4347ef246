"""Gradient checks of the terms: the finite-difference settings, a term checked against one named quantity of a state."""

import numpy as np

from meshrecon.testing import check_gradient

#: Finite differences of the terms' checks: 4 random directions, steps of 1e-7 relative.
FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=4)
#: Those of the terms' functions of the vertices (``value, dV = f(V, ...)``), at the checker's default directions.
FUNCTION_FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False)
#: Those of a stage's assembled objective: x is about 1 mm a unit, steps of 1e-6 (smaller ones drown in the
#: rounding of a value of about 0.5), 6 directions.
STAGE_FD = dict(rel_step=1e-6, taylor_rel_step=1e-3, full=False, n_directions=6)


def check_term(term, state, name, key="V"):
    """Check ``term`` (``value, {name: cotangent}``) with respect to ``state[key]``; the report."""
    def f(x):
        v, cot = term({**state, key: x})
        return v, cot.get(key, np.zeros_like(x))

    rep = check_gradient(f, state[key], name=name, **FD)
    rep.raise_if_failed()
    return rep
