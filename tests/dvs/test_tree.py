import os
import subprocess
import sys

import numpy as np
import pytest

import _meshes

from meshrecon.dvs import compiled
from meshrecon.dvs import dipoles
from meshrecon.dvs.dipoles import DEFAULT_THETA, TREE_MIN_PAIRS, chosen_method, dipole_plan, dipole_sum
from meshrecon.dvs.dipoles import tree_error
from meshrecon.dvs.tree import DipoleTree, check_theta
from meshrecon.testing import check_vjp


@pytest.fixture(scope="module")
def layer(template_2000):
    return _meshes.dipole_layer(template_2000, 6000)


def test_tree_approximates_the_exact_sum(layer):
    X, M, Q = layer
    err = tree_error(X, M, Q)
    assert err["value"] <= 1e-4
    assert max(err["sources"], err["points"]) <= 1e-4 and err["moments"] <= 2e-3
    tree = DipoleTree(X, Q)
    s = tree.stats
    assert s["far_pairs"] > 0 and 0 < s["direct_fraction"] < 0.5  # the far field is used, not everything direct
    assert s["leaves"] < s["nodes"] and s["groups"] >= Q.shape[0] // 32


def test_the_error_falls_with_the_opening_angle(layer):
    X, M, Q = layer
    errors = [tree_error(X, M, Q, theta=t)["value"] for t in (0.7, 0.5, 0.3, 0.15)]
    assert all(a > b for a, b in zip(errors, errors[1:])), errors
    # second order: the error falls at least like theta^3 (here faster)
    assert errors[0] / errors[2] >= (0.7 / 0.3) ** 3


def test_a_tiny_opening_angle_sums_everything_directly(layer):
    X, M, Q = layer
    tree = DipoleTree(X, Q[:500], theta=1e-3)
    assert tree.stats["far_pairs"] == 0 and tree.stats["direct_fraction"] == 1.0
    np.testing.assert_allclose(tree.forward(X, M, Q[:500]), dipole_sum(X, M, Q[:500], "compiled"), rtol=1e-12,
                               atol=1e-15)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_adjoint_is_exact_for_the_approximation(layer, scale):
    # with the plan fixed, the tree's sum is a smooth function of sources, moments and points;
    # its adjoint must match central differences of the *approximation* to rounding
    X, M, Q = layer
    X, Q = X * scale, Q[:1500] * scale
    M = M * scale**2
    tree = DipoleTree(X, Q, theta=0.5)  # a wide angle: most pairs through the expansions
    assert tree.stats["far_pairs"] > tree.stats["groups"]
    for which, x0 in (("sources", X), ("moments", M), ("points", Q)):
        def f(x, which=which):
            args = {"sources": (x, M, Q), "moments": (X, x, Q), "points": (X, M, x)}[which]
            return tree.forward(*args)

        def vjp(x, w, which=which):
            args = {"sources": (x, M, Q), "moments": (X, x, Q), "points": (X, M, x)}[which]
            if which == "points":
                return tree.points_vjp(*args, w)
            return tree.vjp(*args, w)[0 if which == "sources" else 1]

        rep = check_vjp(f, vjp, x0, full=False)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6, (which, rep)


def test_a_wrong_far_field_adjoint_fails_the_check(layer):
    X, M, Q = layer
    tree = DipoleTree(X, Q[:1500], theta=0.5)
    Qs = Q[:1500]

    def wrong(x, w):  # off by 0.1 % of the largest entry: the checker must see it
        gX, _ = tree.vjp(x, M, Qs, w)
        return gX + 1e-3 * np.abs(gX).max() * np.sign(gX)

    rep = check_vjp(lambda x: tree.forward(x, M, Qs), wrong, X, full=False)
    assert not rep.passed


def test_plan_is_shared_and_auto_picks_the_tree(layer, monkeypatch):
    X, M, Q = layer
    n = dipoles.TREE_MIN_SOURCES
    assert chosen_method("auto", n, -(-TREE_MIN_PAIRS // n)) == "tree"
    assert chosen_method("auto", n, TREE_MIN_PAIRS // n - 1) == "compiled"
    assert chosen_method("auto", n - 1, 10**8) == "compiled"  # few sources: the direct sum stays faster
    plan = dipole_plan(X, Q, "tree")
    assert plan.tree is not None and plan.tree.theta == DEFAULT_THETA
    w = np.random.default_rng(1).normal(size=Q.shape[0])
    gX, gM = plan.vjp(X, M, Q, w)
    np.testing.assert_array_equal(gX, dipoles.dipole_sum_vjp(X, M, Q, w, "tree")[0])
    assert np.array_equal(plan.vjp(X, M, Q, np.zeros(Q.shape[0]))[0], np.zeros_like(X))
    monkeypatch.setattr(compiled, "_LIB", False)  # as if installed without a C compiler
    assert chosen_method("auto", 1000, TREE_MIN_PAIRS) == "fmm"
    with pytest.raises(RuntimeError, match="method='tree'.*not built.*C compiler"):
        dipole_sum(X, M, Q, "tree")


@pytest.mark.parametrize("width", ["1", "4"])
def test_vector_widths_agree_to_rounding(layer, width):
    # the far-field loops are compiled once per width; every width gives the same numbers
    X, M, Q = layer
    code = ("import numpy as np, sys\n"
            "from meshrecon.dvs.tree import DipoleTree\n"
            "d = np.load(sys.argv[1]); t = DipoleTree(d['X'], d['Q'])\n"
            "w = np.cos(np.arange(d['Q'].shape[0]))\n"
            "np.savez(sys.argv[2], o=t.forward(d['X'], d['M'], d['Q']), g=t.vjp(d['X'], d['M'], d['Q'], w)[0],"
            " p=t.points_vjp(d['X'], d['M'], d['Q'], w))\n")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        np.savez(os.path.join(tmp, "in.npz"), X=X, M=M, Q=Q[:-7])
        outs = []
        for wd in (width, "8"):
            path = os.path.join(tmp, f"out{wd}.npz")
            subprocess.run([sys.executable, "-c", code, os.path.join(tmp, "in.npz"), path], check=True,
                           env={**os.environ, "MESHRECON_SIMD": wd})
            outs.append(np.load(path))
        for k in ("o", "g", "p"):
            a, b = outs[0][k], outs[1][k]
            assert np.abs(a - b).max() <= 1e-12 * np.abs(b).max(), k


def test_bad_input_names_it(layer):
    X, M, Q = layer
    for theta in (0.0, -1.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="theta"):
            DipoleTree(X, Q, theta=theta)
    with pytest.raises(ValueError, match="theta: expected an opening angle"):
        check_theta(2.0)
    with pytest.raises(ValueError, match="source_leaf: expected a positive integer"):
        DipoleTree(X, Q, source_leaf=0)
    with pytest.raises(ValueError, match="query_leaf: expected a positive integer"):
        DipoleTree(X, Q, query_leaf=True)
    with pytest.raises(ValueError, match="sources: expected at least one source"):
        DipoleTree(np.zeros((0, 3)), Q)
    tree = DipoleTree(X, Q)
    with pytest.raises(ValueError, match="moments"):
        tree.forward(X, M[:-1], Q)
    with pytest.raises(ValueError, match="points"):
        tree.forward(X, M, Q[:-1])
    with pytest.raises(ValueError, match="w"):
        tree.vjp(X, M, Q, np.ones(3))


def test_plan_is_reused_while_nothing_moved_far(layer):
    X, M, Q = layer
    dipoles._PLANS.clear()
    a = dipole_plan(X, Q, "tree").tree
    tol = dipoles.PLAN_REUSE_TOL * np.ptp(X, axis=0).max()
    assert dipole_plan(X + 0.5 * tol, Q - 0.5 * tol, "tree").tree is a  # a gradient check's steps, a fit's late steps
    assert dipole_plan(X, Q, "tree", theta=0.5).tree is not a  # another angle: its own plan
    c = dipole_plan(X + 2 * tol, Q, "tree").tree
    assert c is not a and dipole_plan(X + 2 * tol, Q, "tree").tree is c
    assert dipole_plan(X[:-1], Q, "tree").tree is not c  # other sizes
