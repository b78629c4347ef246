"""The compiled C library: built here, its threads from the environment, safe across fork, a stale build refused."""

import numpy as np
import pytest

import _meshes
import os
import subprocess
import sys

from meshrecon.dvs.compiled import compiled_available, compiled_info
from meshrecon.dvs.dipoles import chosen_method, dipole_sum, dipole_sum_vjp


@pytest.fixture(scope="module")
def layer(template_2000):
    return _meshes.dipole_layer(template_2000, 3000)


def test_compiled_kernels_are_built_here():
    # ./setup.sh builds them (pip install -e . with a C compiler); a broken build must fail
    # a test rather than fall back silently to the slow paths.
    info = compiled_info()
    assert compiled_available() and info["available"] and info["threads"] >= 1 and info["simd_width"] in (1, 4, 8)


@pytest.mark.parametrize("env,threads", [({"OMP_NUM_THREADS": "1"}, "1"), ({"MESHRECON_THREADS": "3"}, "3"),
                                         ({"MESHRECON_THREADS": "2", "OMP_NUM_THREADS": "5"}, "2")])
def test_compiled_threads_follow_the_environment(env, threads):
    code = "from meshrecon.dvs.compiled import compiled_info; print(compiled_info()['threads'])"
    full = {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "MESHRECON_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env={**full, **env})
    assert out.stdout.strip() == threads


def test_compiled_threads_agree_and_survive_fork(layer, monkeypatch):
    X, M, Q = layer
    w = np.random.default_rng(6).standard_normal(Q.shape[0])
    Q4, w4 = np.tile(Q, (4, 1)), np.tile(w, 4)  # enough pairs for the calls to start threads
    monkeypatch.setenv("MESHRECON_THREADS", "1")
    one = (dipole_sum(X, M, Q4, "compiled"), *dipole_sum_vjp(X, M, Q4, w4, "compiled"))
    monkeypatch.setenv("MESHRECON_THREADS", "3")
    three = (dipole_sum(X, M, Q4, "compiled"), *dipole_sum_vjp(X, M, Q4, w4, "compiled"))
    for a, b in zip(one, three):
        np.testing.assert_array_equal(a, b)  # each output is summed by one thread, in one order
    # a forked child can use the sums after the parent did (an OpenMP pool would hang it)
    code = ("import multiprocessing as mp, numpy as np\n"
            "from meshrecon.dvs.dipoles import dipole_sum\n"
            "X = np.random.default_rng(0).normal(size=(2000, 3)); Q = 3 * X[:, ::-1].copy()\n"
            "Q = np.tile(Q, (10, 1)); o = dipole_sum(X, X, Q, 'compiled')\n"
            "def child(_): return float(dipole_sum(X, X, Q, 'compiled')[0])\n"
            "with mp.get_context('fork').Pool(2) as p: r = p.map(child, range(2))\n"
            "print(r == [float(o[0])] * 2)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "MESHRECON_THREADS": "2"})
    assert out.returncode == 0 and out.stdout.strip() == "True", out.stderr


def test_a_stale_build_is_refused_with_a_warning(monkeypatch, tmp_path):
    from meshrecon.dvs import compiled

    built = compiled._ABI_VERSION
    monkeypatch.setattr(compiled, "_LIB", None)
    monkeypatch.setattr(compiled, "_ABI_VERSION", 999)  # as if the Python side were newer than the build
    with pytest.warns(RuntimeWarning, match=f"unusable compiled dipole kernels.*interface version {built}, expected 999"
                                            ".*pip install -e"):
        assert not compiled_available()
    assert chosen_method("auto", 100, 100) == "dense"
    monkeypatch.setattr(compiled, "_LIB", None)
    monkeypatch.setattr(compiled, "_ABI_VERSION", built)
    assert compiled_available()
