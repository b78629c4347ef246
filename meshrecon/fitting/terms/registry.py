"""Which terms a stage has: one entry per kind of term, in the order their values are summed.

Every entry is a function ``entry(ctx) -> (terms, constraints)`` of the stage's context
(:class:`meshrecon.fitting.stages.StageContext`: the template precompute, the stage's sample
points, the options, the stage, its blocks by name and its occupancy), returning the terms
and MMA constraints it adds to the stage (both empty where it does not apply). A new term is
a module of this package (its math, its term class, its entry) and two lines here: its import and
its place in :data:`STAGE_TERMS`.
"""

from __future__ import annotations

from .data import cavity_data_terms, data_terms
from .priors import base_prior_terms, mode_prior_terms, rim_height_terms, shift_prior_terms
from .quality import quality_terms
from .regularisers import smoothness_terms
from .rim_guard import rim_guard_terms
from .thickness import thickness_terms
from .volume import cavity_bound_terms, incompressibility_terms

__all__ = ["STAGE_TERMS", "stage_terms"]

#: Every kind of term a stage may have, in the order the objective sums them.
STAGE_TERMS = [
    data_terms,
    cavity_data_terms,
    thickness_terms,
    cavity_bound_terms,
    incompressibility_terms,
    mode_prior_terms,
    quality_terms,
    rim_guard_terms,
    smoothness_terms,
    shift_prior_terms,
    base_prior_terms,
    rim_height_terms,
]


def stage_terms(ctx, entries=None) -> tuple[list, list]:
    """The terms and constraints of the stage ``ctx``: every entry of ``entries`` (default
    :data:`STAGE_TERMS`) in order."""
    terms, constraints = [], []
    for entry in STAGE_TERMS if entries is None else entries:
        t, c = entry(ctx)
        terms += t
        constraints += c
    return terms, constraints
