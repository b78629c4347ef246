"""The measuring commands: ``evaluate`` (a mesh against a label volume), ``baseline`` (marching cubes, the
vertex-wise fit), ``clinical`` (volumes, EF, strains of two fits), ``benchmark`` (the comparison table, the real cases)."""

from __future__ import annotations

import json
import os
import sys

import numpy as np

from .common import add_label_flags, check_out, label_values, nifti_inputs, fit_options, write_json_or_print


def _cmd_evaluate(args) -> int:
    from ..io.meshes import read_mesh
    from ..io.volumes import read_label_volumes, read_labels
    from ..evaluation.metrics import evaluation_report

    if args.json:
        check_out(args.json, "file", True, "--json")
    mesh = read_mesh(args.mesh)
    truth = read_labels(nifti_inputs([args.truth], "--truth")[0])
    truth.mask(args.label)  # a clear error if the label is absent
    slices = read_label_volumes(nifti_inputs(args.slices, "--slices")) if args.slices else None
    rep = evaluation_report(mesh.V, mesh.F, truth, args.label, slices=slices, n_points=args.points, seed=args.seed)
    for note in rep.get("notes", []):
        print(f"meshrecon evaluate: warning: {note}", file=sys.stderr)
    rep.update({"mesh": args.mesh, "truth": args.truth, "label": args.label})
    write_json_or_print(rep, args.json)
    return 0


def _cmd_baseline(args) -> int:
    from ..evaluation.baselines import marching_cubes_mesh, taubin_smooth
    from ..io.meshes import write_mesh
    from ..io.volumes import read_label_volumes

    if args.method == "coord":
        from .fit import run_fit

        myo, cavity, rv = label_values(args)
        options = fit_options(myo=myo, cavity=cavity, rv=rv, model="coord", progress=not args.quiet)
        return run_fit(args.inputs, options, args.out, args.force)
    myo, _, _ = label_values(args)
    check_out(args.out, "file", args.force)
    vols = read_label_volumes(nifti_inputs(args.inputs))
    stack = max(vols, key=lambda v: int(np.prod(v.shape)))
    V, F = marching_cubes_mesh(stack, myo)
    if args.smooth:
        V, F = taubin_smooth(V, F, iterations=args.iterations)
    write_mesh(args.out, V, F, force=args.force)
    from ..evaluation.metrics import mesh_quality

    q = mesh_quality(V, F)
    print(f"wrote {args.out}: marching cubes{' + Taubin' if args.smooth else ''} of {stack.name}, "
          f"{q['vertices']} vertices, {q['faces']} faces, GAR {q['gar']:.4f}, genus {q['genus']}")
    return 0


def _cmd_clinical(args) -> int:
    from ..lv.clinical import clinical_measures
    from ..outputs.folder import read_fit_folder

    if args.csv:
        check_out(args.csv, "file", args.force, "--csv")
    if os.path.realpath(args.ed) == os.path.realpath(args.es):
        raise ValueError(f"--ed and --es: both name {args.ed}; give the end-diastole and the end-systole fit")
    ed, es = (read_fit_folder(f, need_regions="clinical measures") for f in (args.ed, args.es))
    if ed.is_biv != es.is_biv:
        raise ValueError(f"{args.ed} and {args.es}: one is a biventricular fit and the other is not; give two fits "
                         "of the same template")
    (V_ed, F, reg), (V_es, F_es, _) = ed.part("lv"), es.part("lv")
    if F.shape != F_es.shape or not np.array_equal(F, F_es):
        raise ValueError(f"{args.ed} and {args.es}: the two fits do not share the template connectivity")
    if np.array_equal(V_ed, V_es):
        raise ValueError(f"{args.ed} and {args.es}: the two meshes are identical; give the end-diastole and the "
                         "end-systole fit")
    frames = tv = None
    tpl = ed.template()
    if tpl is not None and tpl.F.shape == F.shape and np.array_equal(tpl.F, F):
        frames, tv = tpl.frames, tpl.V
    out = clinical_measures(V_ed, V_es, F, reg, frames, tv)
    if ed.is_biv:
        from ..biv.function import rv_clinical

        out.update(rv_clinical(ed, es))
    if frames is None:
        out["strain_unavailable"] = "the fits do not record a canonical template, whose frames give the directions"
    if args.csv:
        from ..io.atomic import atomic_path

        with atomic_path(args.csv, force=args.force) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(",".join(out) + "\n" + ",".join(str(v) for v in out.values()) + "\n")
    write_json_or_print(out)
    return 0


def _cmd_benchmark(args) -> int:
    from ..evaluation.comparison import comparison_rows, rows_to_markdown, write_table

    if args.real is not None:
        from ..evaluation.real import run_real_benchmark

        for row in run_real_benchmark(args.real, args.real_cases, ablations=not args.no_ablations,
                                      shift_rms=tuple(args.shift_rms), seeds=tuple(args.seeds),
                                      sample_seeds=tuple(args.sample_seeds), ceiling=not args.no_ceiling):
            print(json.dumps(row), flush=True)
        return 0

    def show(r):
        if not args.quiet:
            conv = {"yes": "", "no": "  (a stage stopped at its budget)"}.get(r["converged"], "")
            print(f"  {r['case']:14s} {r['method']:17s} Dice {r['dice_3d']:.3f}  GAR {r['gar']:.3f}  {r['seconds']:.1f} s"
                  + conv, flush=True)

    rows = comparison_rows(cases=args.cases, methods=args.methods, progress=show)
    paths = write_table(rows, args.out)
    print(rows_to_markdown(rows))
    print("wrote " + ", ".join(os.path.relpath(p) for p in paths.values()))
    return 0


def register_evaluate(sub) -> None:
    """The ``evaluate`` sub-command's arguments."""
    e = sub.add_parser("evaluate", help="Dice, Chamfer, Hausdorff and quality of a mesh against a label volume")
    e.add_argument("mesh", help="mesh file (world mm)")
    e.add_argument("--truth", required=True, help="label volume (.nii/.nii.gz) to compare with")
    e.add_argument("--label", required=True, type=int, help="label value of the structure")
    e.add_argument("--slices", nargs="*", help="label files whose planes get a 2-D Dice each")
    e.add_argument("--points", type=int, default=20000, help="points sampled per surface for distances")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--json", help="also write the JSON to this file")
    e.set_defaults(func=_cmd_evaluate)


def register_baseline(sub) -> None:
    """The ``baseline`` sub-command's arguments."""

    b = sub.add_parser("baseline", help="baseline reconstructions: marching cubes (mc) or vertex-wise DVS (coord)")
    b.add_argument("method", choices=["mc", "coord"])
    b.add_argument("inputs", nargs="+", metavar="INPUT")
    add_label_flags(b)
    b.add_argument("--smooth", action="store_true", help="mc: Taubin smoothing (Open3D)")
    b.add_argument("--iterations", type=int, default=30, help="mc: Taubin iterations (default 30)")
    b.add_argument("--quiet", action="store_true")
    b.add_argument("--force", action="store_true")
    b.add_argument("--out", required=True, help="mc: mesh file; coord: output folder")
    b.set_defaults(func=_cmd_baseline)


def register_clinical(sub) -> None:
    """The ``clinical`` sub-command's arguments."""
    c = sub.add_parser("clinical", help="EDV, ESV, EF, mass and global strains from an ED and an ES fit (of "
                                        "biventricular fits also RVEDV, RVESV, RVSV, RVEF and RV free-wall GLS)")
    c.add_argument("--ed", required=True, help="output folder of the end-diastole fit")
    c.add_argument("--es", required=True, help="output folder of the end-systole fit")
    c.add_argument("--csv", help="also write one CSV row here")
    c.add_argument("--force", action="store_true")
    c.set_defaults(func=_cmd_clinical)


def register_benchmark(sub) -> None:
    """The ``benchmark`` sub-command's arguments."""
    from ..evaluation.comparison import CASES
    from ..evaluation.comparison import METHODS as BENCH_METHODS

    m = sub.add_parser("benchmark", help="the comparison table on the phantoms (Markdown and CSV)")
    m.add_argument("--out", default="benchmark", help="folder for comparison.md and comparison.csv (default ./benchmark)")
    m.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    m.add_argument("--methods", nargs="+", default=list(BENCH_METHODS), choices=BENCH_METHODS,
                   help="rows to run (default: all; the paper's quadratures are 'GHD+DVS (vertex)' and "
                        "'GHD+DVS (face)')")
    m.add_argument("--quiet", action="store_true")
    m.add_argument("--real", metavar="DIR", default=None,
                   help="instead, the real-anatomy benchmark of DIR/cases.json (as benchmarks/bench_real.py): one JSON "
                        "line per fit, ablation, ED/ES pair, shifted stack, sampling-seed spread and dense truth")
    m.add_argument("--real-cases", nargs="+", default=None, metavar="NAME", help="with --real: these cases only")
    m.add_argument("--no-ablations", action="store_true", help="with --real: the defaults and --shifts none only")
    m.add_argument("--shift-rms", nargs="*", type=float, default=[1.0, 2.0, 4.0], metavar="MM",
                   help="with --real: RMS of the synthetic breath-hold shifts (none given: no shifted stacks)")
    m.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="with --real: seeds of the shifts")
    m.add_argument("--sample-seeds", nargs="*", type=int, default=[1, 2], metavar="SEED",
                   help="with --real: other seeds of the point sampling for every case's default fit (none given: skip)")
    m.add_argument("--no-ceiling", action="store_true",
                   help="with --real: skip the fits of the dense truths themselves (the sparse cases' ceiling)")
    m.set_defaults(func=_cmd_benchmark)
