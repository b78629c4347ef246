"""The data terms: the myocardium's and the cavity's soft Dice, to the vertices and to the points."""

import numpy as np
import pytest

import _meshes
from meshrecon.dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature
from meshrecon.fitting.terms import DataTerm

from _terms import check_term


@pytest.mark.parametrize("occupancy", [SignedDistance(tau=1.0), SoftOccupancy(VertexQuadrature(method="compiled"), 8.0),
                                       SoftOccupancy(FaceQuadrature(method="dense"), 8.0)], ids=["sdf", "vertex", "face"])
def test_data_term_to_vertices_and_points(template_small, occupancy):
    from meshrecon.dvs.sampling import SampleSet

    V = template_small.V
    P = _meshes.band_points(V, template_small.F, n=200, width=3.0)
    y = (np.random.default_rng(3).random(P.shape[0]) < 0.5).astype(float)
    samples = SampleSet(P, y, np.ones(P.shape[0]), np.zeros(P.shape[0], np.int64), np.zeros(P.shape[0], np.int64))
    term = DataTerm(samples, occupancy, template_small.F)
    check_term(term, {"V": V}, "data/V")
    check_term(term, {"V": V, "P": P}, "data/P", key="P")


def test_cavity_data_term_to_vertices_and_points(template_small):
    """The closed cavity (endocardium + cap centre) against cavity-labelled points: both cotangents."""
    from meshrecon.dvs.sampling import SampleSet
    from meshrecon.fitting.terms import CavityDataTerm, cavity_labels
    from meshrecon.lv.cavity import cavity_precompute

    cav = cavity_precompute(template_small)
    V = _meshes.deformed_template(template_small, amplitude=0.5)[0]
    Vc = cav.vertices(V)
    P = _meshes.band_points(Vc, cav.faces, n=200, width=3.0)
    values = np.where(np.random.default_rng(4).random(P.shape[0]) < 0.5, 1, 0)
    n = P.shape[0]
    samples = SampleSet(P, np.zeros(n), np.ones(n), np.zeros(n, np.int64), np.zeros(n, np.int64), values=values)
    yc = cavity_labels(samples, 1)
    assert yc.sum() == (values == 1).sum()
    term = CavityDataTerm(samples, yc, SignedDistance(tau=1.0), cav, 0.7)
    check_term(term, {"V": V}, "cavity_data/V")
    check_term(term, {"V": V, "P": P}, "cavity_data/P", key="P")
    with pytest.raises(ValueError, match="the cavity term needs every point's label value"):
        cavity_labels(SampleSet(P, np.zeros(n), np.ones(n), np.zeros(n, np.int64), np.zeros(n, np.int64)), 1)
