"""Simulation-ready volumetric meshes: accuracy on the analytic shell, quality and cost on fits.

One JSON line per row:

* ``laplace_convergence``: the P1 solver against ``u = sin(pi x) sin(pi y) sin(pi z)`` on the unit
  cube (``-lap u = 3 pi^2 u``), RMS nodal error per refinement and the observed orders;
* ``shell``: the confocal prolate-spheroidal shell of :mod:`meshrecon.volume.phantom` (exact
  transmural field and local frames): transmural RMS / max error, helix-angle RMS error of the
  LDRB fibres away from the base (z < -5 mm) and the axis (> 5 mm), with and without those
  regions;
* ``fit``: a fit of a label file (the shipped ED sample, and each ``--real`` case) through the
  whole ``meshrecon volume`` path (tetrahedra, coordinates, fibres, every file format): element
  quality (min dihedral angle and the distribution of each tetrahedron's smallest one, radius
  ratio, inverted count), tet volume against the surface's, edge lengths (surface and all), and
  the split of the time (meshing, laplace, fibres, writing);
* ``cycle``: a ``meshrecon cycle`` of the shipped cine sample (or ``--cycle-dir``): frames, one
  connectivity, the smallest tetrahedron and dihedral angle over the cycle, the time of the motion.

Run: ``python benchmarks/bench_volume.py [--edge 1.5] [--real DIR] [--real-cases NAME ...]
[--cycle-dir DIR] [--skip cycle ...]``. ``MESHRECON_THREADS`` sets gmsh's threads.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

ROWS = ("laplace_convergence", "shell", "fit", "cycle")
REAL_CASES = ("ukbb_ED_10mm", "bivme_patient1_ED_sax6_lax5")


def _row(**kw):
    print(json.dumps(kw), flush=True)


def laplace_convergence(sizes=(8, 16, 32)):
    from skfem import MeshTet

    from meshrecon.volume import solve_laplace

    errors, seconds = [], []
    for n in sizes:
        g = np.linspace(0.0, 1.0, n + 1)
        m = MeshTet.init_tensor(g, g, g)
        X, T = m.p.T.copy(), m.t.T.copy()
        t0 = time.perf_counter()
        u = solve_laplace(X, T, {0.0: m.boundary_nodes()},
                          rhs=lambda x, y, z: 3 * np.pi**2 * np.sin(np.pi * x) * np.sin(np.pi * y) * np.sin(np.pi * z))
        seconds.append(round(time.perf_counter() - t0, 3))
        errors.append(float(np.sqrt(np.mean((u - np.prod(np.sin(np.pi * X), axis=1)) ** 2))))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    _row(name="laplace_convergence", cells_per_side=list(sizes), rms_error=[round(e, 7) for e in errors],
         order=[round(float(r), 3) for r in rates], seconds=seconds)


def shell(edge_mm):
    from meshrecon.volume import CanonicalFrame, helix_angles, ldrb_fibres, tet_quality, tetrahedralize
    from meshrecon.volume import ventricular_coordinates
    from meshrecon.volume.phantom import SHELL

    V, F, tags = SHELL.surface(edge_mm)
    t0 = time.perf_counter()
    mesh = tetrahedralize(V, F, tags, edge_mm)
    t_mesh = time.perf_counter() - t0
    t0 = time.perf_counter()
    c = ventricular_coordinates(mesh, CanonicalFrame(np.eye(3), 1.0, np.zeros(3)))
    t_lap = time.perf_counter() - t0
    fib = ldrb_fibres(c.grad_transmural, c.grad_apicobasal, c.transmural[mesh.T].mean(axis=1))
    err = c.transmural - SHELL.transmural(mesh.X)
    C = mesh.X[mesh.T].mean(axis=1)
    e_c, e_l, _ = SHELL.local_frames(C)
    p = SHELL.transmural(C)
    e = (helix_angles(fib.f, e_c, e_l) - (60.0 * (1 - p) - 60.0 * p) + 90.0) % 180.0 - 90.0
    away = (C[:, 2] < -5.0) & (np.hypot(C[:, 0], C[:, 1]) > 5.0)
    q = tet_quality(mesh.X, mesh.T)
    _row(name="shell", edge_mm=edge_mm, a_endo=SHELL.a_endo, c_endo=SHELL.c_endo, a_epi=SHELL.a_epi,
         tets=q["tets"], nodes=q["nodes"], transmural_rms=round(float(np.sqrt(np.mean(err**2))), 5),
         transmural_max=round(float(np.abs(err).max()), 5),
         helix_rms_deg_away_from_base=round(float(np.sqrt(np.mean(e[away] ** 2))), 3),
         helix_rms_deg_everywhere=round(float(np.sqrt(np.mean(e**2))), 3),
         min_dihedral_deg=round(q["min_dihedral_deg"], 2), inverted=q["inverted"],
         seconds={"meshing": round(t_mesh, 3), "laplace": round(t_lap, 3)})


def _edges(V, F):
    return np.linalg.norm(V[F] - V[np.roll(F, 1, axis=1)], axis=2).ravel()


def fit_row(name, inputs, labels, edge_mm, folder):
    from meshrecon.fitting import FitOptions, fit_labels
    from meshrecon.outputs import write_fit_outputs
    from meshrecon.io.volumes import read_label_volumes
    from meshrecon.volume import volume_from_fit, write_volume_outputs
    from meshrecon.volume.tetmesh import dihedral_angles

    volumes = read_label_volumes(inputs)
    t0 = time.perf_counter()
    res = fit_labels(volumes, FitOptions(myo=labels["myo"], cavity=labels.get("cavity"), rv=labels.get("rv")))
    t_fit = time.perf_counter() - t0
    fit_dir = os.path.join(folder, f"{name}_fit")
    write_fit_outputs(res, volumes, fit_dir, overlay=False)
    t0 = time.perf_counter()
    vol = volume_from_fit(fit_dir, edge_mm=edge_mm)
    rep = write_volume_outputs(vol, os.path.join(folder, f"{name}_volume"), formats=("vtu", "xdmf", "carp"))
    total = time.perf_counter() - t0
    smallest = dihedral_angles(vol.mesh.X, vol.mesh.T).min(axis=1)
    q = rep["quality"]
    _row(name="fit", case=name, edge_mm=edge_mm, tets=q["tets"], nodes=q["nodes"],
         surface_edge_mm_mean=round(float(_edges(vol.mesh.X, vol.mesh.facets).mean()), 3),
         edge_mm_mean=round(q["edge_mm_mean"], 3), edge_mm_p5_p95=[round(q["edge_mm_p5"], 3), round(q["edge_mm_p95"], 3)],
         min_dihedral_deg=round(q["min_dihedral_deg"], 2),
         smallest_dihedral_percentiles_deg={str(k): round(float(np.percentile(smallest, k)), 2) for k in (0.1, 1, 5, 50)},
         tets_below_15_deg=int(np.count_nonzero(smallest < 15.0)), radius_ratio_min=round(q["radius_ratio_min"], 4),
         inverted=q["inverted"], volume_ml=round(q["volume_ml"], 4), surface_volume_ml=rep["surface_volume_ml"],
         volume_error_pct=rep["volume_error_pct"], fit_dice=round(res.dice_on_samples()["overall"], 4),
         fit_seconds=round(t_fit, 2), seconds=rep["seconds"], volume_seconds_total=round(total, 3),
         notes=[n for n in rep["notes"] if "optimisation" in n])


def cycle_row(cycle_dir, edge_mm, folder):
    from meshrecon.volume import volume_of_cycle, write_volume_outputs

    t0 = time.perf_counter()
    res = volume_of_cycle(cycle_dir, edge_mm=edge_mm)
    rep = write_volume_outputs(res, os.path.join(folder, "cycle_volume"), formats=("vtu",))
    c = rep["cycle"]
    _row(name="cycle", source=os.path.basename(os.path.normpath(cycle_dir)), frames=len(c["frames"]),
         reference_frame=c["reference_frame"], tets=rep["quality"]["tets"], nodes=rep["quality"]["nodes"],
         connectivity="one", inverted=c["inverted"], smallest_tet_volume_mm3=round(c["smallest_tet_volume_mm3"], 5),
         min_dihedral_deg_over_cycle=round(c["min_dihedral_deg"], 2),
         min_dihedral_deg_per_frame=[round(r["min_dihedral_deg"], 1) for r in c["per_frame"]],
         myocardium_ml_range=[round(min(r["volume_ml"] for r in c["per_frame"]), 3),
                              round(max(r["volume_ml"] for r in c["per_frame"]), 3)],
         substeps=max(r["substeps"] for r in c["per_frame"]), seconds=rep["seconds"],
         total_seconds=round(time.perf_counter() - t0, 3))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--edge", type=float, default=1.5, help="target edge length, mm")
    ap.add_argument("--real", default=None, help="folder with cases.json (default: the shipped data_samples/real)")
    ap.add_argument("--real-cases", nargs="*", default=list(REAL_CASES), help="names of the real cases to run")
    ap.add_argument("--cycle-dir", default=None, help="a meshrecon cycle folder (default: a cycle of the shipped cine)")
    ap.add_argument("--skip", nargs="*", default=[], choices=ROWS)
    args = ap.parse_args(argv)
    from meshrecon.lv.sample_data import sample_folder, sample_paths

    with tempfile.TemporaryDirectory(prefix="meshrecon-bench-volume-") as folder:
        if "laplace_convergence" not in args.skip:
            laplace_convergence()
        if "shell" not in args.skip:
            shell(args.edge)
        if "fit" not in args.skip:
            fit_row("sample_ed_sax", [sample_paths()["ed_sax"]], {"myo": 2, "cavity": 1, "rv": 3}, args.edge, folder)
            real = args.real or os.path.join(sample_folder(), "real")
            with open(os.path.join(real, "cases.json"), encoding="utf-8") as fh:
                cases = {c["name"]: c for c in json.load(fh)["cases"]}
            for name in args.real_cases:
                if name not in cases:
                    sys.exit(f"--real-cases: {name!r} is not in {real}/cases.json (it has {', '.join(cases)})")
                c = cases[name]
                fit_row(name, [os.path.join(real, p) for p in c["inputs"]], c["labels"], args.edge, folder)
        if "cycle" not in args.skip:
            cycle_dir = args.cycle_dir
            if cycle_dir is None:
                from meshrecon.cycle import fit_cycle
                from meshrecon.outputs import write_cycle_outputs
                from meshrecon.fitting import FitOptions
                from meshrecon.io.cine import read_cine_inputs

                p = sample_paths()
                views = read_cine_inputs([p["cine_sax"], p["cine_lax_4ch"], p["cine_lax_2ch"]])
                cycle_dir = os.path.join(folder, "cine_sample_cycle")
                write_cycle_outputs(fit_cycle(views, FitOptions(myo=2, cavity=1, rv=3)), cycle_dir, animation=False)
            cycle_row(cycle_dir, args.edge, folder)


if __name__ == "__main__":
    main()
