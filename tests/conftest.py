import os
import sys

if os.environ.get("PYTEST_XDIST_WORKER"):
    # pytest-xdist runs two test processes side by side (setup.cfg's -n 2): one thread each for the
    # compiled kernels, gmsh and BLAS (OpenBLAS falls back on OMP_NUM_THREADS), or the two would share
    # two cores between four threads and run slower than one process did. Before numpy is imported.
    os.environ.setdefault("MESHRECON_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import _meshes  # noqa: E402

from meshrecon.lv.template import lv_template  # noqa: E402

SCALES = [0.01, 1.0, 100.0]


@pytest.fixture(scope="session")
def template_small():
    return lv_template(800)


@pytest.fixture(scope="session")
def ed():
    """The analytic end-diastole phantom."""
    from meshrecon.lv.phantoms import end_diastole

    return end_diastole()


@pytest.fixture(scope="session")
def truth(ed):
    """Its dense truth, 2 mm voxels: what 3-D Dice floors are measured against."""
    from meshrecon.lv.phantoms import dense_stack

    return dense_stack(ed, spacing=(2.0, 2.0, 2.0))


@pytest.fixture(scope="session")
def template_2000():
    return lv_template(2000)


@pytest.fixture(params=["bumpy_sphere", "template"])
def smooth_mesh(request, template_small):
    """A curved closed mesh: a bumpy icosphere or the 800-face LV template (unit scale)."""
    if request.param == "template":
        V = template_small.V / 40.0  # about unit size; tests multiply by their scale
        return V, template_small.F
    return _meshes.bumpy_sphere()


@pytest.fixture(params=SCALES, ids=lambda s: f"scale{s:g}")
def scale(request):
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def lv_label_volumes(template, sax_spacing=(1.5, 1.5, 8.0), n_sax=11, with_lax=True):
    """A short-axis stack on an oblique plane (and a long-axis slice) of the template phantom.

    Labels: 0 background, 1 cavity, 2 myocardium.
    """
    from meshrecon.dvs.rasterize import mesh_labels
    from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix
    from meshrecon.lv.cavity import cavity_mesh

    R = rotation_matrix(quaternion_from_axis_angle([1.0, 0.4, 0.2], 0.5))
    Vw = template.V @ R.T + np.array([12.0, -30.0, 55.0])  # the phantom in world mm
    Vc, Fc = cavity_mesh(template, Vw)
    meshes = [(Vw, template.F, 2), (Vc, Fc, 1)]
    # SAX: slices perpendicular to the long axis, through-plane spacing along it
    axis = R @ np.array([0.0, 0.0, 1.0])
    u = R @ np.array([1.0, 0.0, 0.0])
    v = np.cross(axis, u)
    A = np.eye(4)
    A[:3, 0], A[:3, 1], A[:3, 2] = u * sax_spacing[0], v * sax_spacing[1], axis * sax_spacing[2]
    n_in = int(np.ceil(90 / sax_spacing[0]))
    A[:3, 3] = Vw.mean(0) - A[:3, 0] * n_in / 2 - A[:3, 1] * n_in / 2 + axis * (-48.0)
    sax = mesh_labels(meshes, A, (n_in, n_in, n_sax))
    out = [sax]
    if with_lax:
        B = np.eye(4)
        B[:3, 0], B[:3, 1], B[:3, 2] = u * 1.5, axis * 1.5, v * 8.0
        B[:3, 3] = Vw.mean(0) - u * 1.5 * n_in / 2 + axis * (-1.5 * 40)
        out.append(mesh_labels(meshes, B, (n_in, 70, 1)))
    return out, Vw


@pytest.fixture(scope="session")
def lv_phantom(template_small):
    return lv_label_volumes(template_small)


# --- fits several test files use: made once per run, shared by the test processes ---


@pytest.fixture(scope="session")
def shared(tmp_path_factory):
    """``shared(name, build)``: ``build()``'s value, computed once per test run and shared by pytest-xdist's
    test processes (pickled under the run's common temporary folder, one process building while the others
    wait on its lock); every call returns a fresh copy, so no test sees what another changed."""
    import fcntl
    import pickle

    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    memo = {}

    def get(name, build):
        if name not in memo:
            path = root / f"shared-{name}.pickle"
            with open(root / f"shared-{name}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)
                if not path.exists():
                    tmp = path.with_suffix(f".{os.getpid()}.tmp")
                    tmp.write_bytes(pickle.dumps(build()))
                    os.replace(tmp, path)
                memo[name] = path.read_bytes()
        return pickle.loads(memo[name])

    return get


@pytest.fixture(scope="session")
def phantom_fit(ed, shared):
    """``phantom_fit(name)``: ``(result, volumes)``, the default fit (``FitOptions(myo=2, cavity=1, rv=3)``) of
    ``_phantoms.lv_inputs(ed, name)``, made once per run."""
    from meshrecon.fitting import FitOptions, fit_labels

    from _phantoms import lv_inputs

    def get(name):
        vols = lv_inputs(ed, name)
        return shared(f"phantom-{name}", lambda: fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3))), vols

    return get


# --- both ventricles: the biventricular phantom's fit, made once per run (it takes seconds) ---


@pytest.fixture(scope="session")
def biv_ed():
    from meshrecon.biv.phantom import biv_phantom

    return biv_phantom()


@pytest.fixture(scope="session")
def biv_options():
    from meshrecon.fitting import FitOptions

    return FitOptions(myo=2, cavity=1, rv=3, template="biv", progress=False)


@pytest.fixture(scope="session")
def biv_fit_ed(biv_ed, biv_options, shared):
    """``(result, volumes)``: both ventricles fitted to the phantom's 10 mm stack and 4ch and 2ch planes."""
    from meshrecon.biv import fit_biv

    from _biv import phantom_inputs

    vols = phantom_inputs(biv_ed)
    return shared("biv-phantom-ed", lambda: fit_biv(vols, biv_options)), vols
