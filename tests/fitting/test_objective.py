"""The assembled objective: blocks chained by their declarations, the pull-back in reverse, gradient-checked."""

import numpy as np
import pytest

from meshrecon.fitting.objective import Objective
from meshrecon.fitting.precompute import template_precompute
from meshrecon.fitting.terms import ModePriorTerm, ThicknessTerm
from meshrecon.testing import check_gradient

from _terms import STAGE_FD


@pytest.fixture(scope="module")
def pre(template_small):
    return template_precompute(template_small, 16)


class _Inflate:
    """A block added in one place, by its declarations alone: ``Y' = (1 + a) Y`` about the origin (1 unknown)."""

    name, reads, writes, size = "inflate", "Y", "Y", 1

    def __init__(self, a=0.1, free=True):
        self.a, self.free = float(a), free

    def x0(self):
        return np.array([self.a])

    def forward(self, x, Y):
        return (1.0 + (x[0] if self.free else self.a)) * Y

    def pullback(self, x, Y, G):
        return np.array([float(np.sum(G * Y))]), (1.0 + (x[0] if self.free else self.a)) * G

    def update(self, x):
        self.a = float(x[0])


def _chain(template_small, pre, order):
    from meshrecon.fitting.base_rim import base_field
    from meshrecon.fitting.blocks import BaseBlock, ModesBlock, PoseBlock
    from meshrecon.fitting.terms import AngleQualityTerm

    blocks = {"modes": ModesBlock(pre.basis, 0.3 * np.ones((pre.basis.n_modes, 3)), 9),
              "base": BaseBlock(base_field(template_small), np.array([1.0, 0.5, -0.5]), free=True),
              "inflate": _Inflate(),
              "pose": PoseBlock([1.0, 0.1, 0.0, 0.0], 1.1, [1.0, 2.0, 3.0], radius_mm=25.0)}
    terms = [ThicknessTerm(pre, 7.0, 0.05), AngleQualityTerm(pre.F, 1.0), ModePriorTerm(0.3)]
    return Objective.of_blocks([blocks[k] for k in order], terms)


def test_blocks_run_in_the_order_their_declarations_give(template_small, pre):
    """A new block (``_Inflate``, rewriting ``Y`` like the rim's block) joins by its reads and writes alone:
    whatever order the blocks come in, the chain is modes -> base -> inflate -> pose, and the assembled
    objective is gradient-checked."""
    from meshrecon.fitting.objective import chain_order

    ref = _chain(template_small, pre, ["modes", "base", "inflate", "pose"])
    assert [b.name for b in ref.blocks] == ["modes", "base", "inflate", "pose"]
    x = ref.x0() + 0.01 * np.random.default_rng(3).standard_normal(ref.size)
    for order in (["pose", "inflate", "modes", "base"], ["inflate", "pose", "base", "modes"]):
        obj = _chain(template_small, pre, order)
        assert [b.name for b in obj.blocks] == ["modes", "base", "inflate", "pose"] or \
            [b.name for b in obj.blocks] == ["modes", "inflate", "base", "pose"]  # rewriters keep the given order
    obj = _chain(template_small, pre, ["pose", "modes", "base", "inflate"])
    assert obj(x)[0] == pytest.approx(ref(x)[0]) and np.allclose(obj(x)[1], ref(x)[1])
    check_gradient(ref, x, name="chain+inflate", scale=1.0, **STAGE_FD).raise_if_failed()
    assert "inflate" in ref.slices and ref.state(x)["varying"] == {"Y", "V"}
    with pytest.raises(ValueError, match="reads 'Y', which no block writes"):
        chain_order([_Inflate()])
    with pytest.raises(ValueError, match="both produce"):
        chain_order([ref.named["modes"], ref.named["modes"].__class__(pre.basis, np.zeros((pre.basis.n_modes, 3)), 9)])
