"""The ``template``, ``fit`` and ``demo`` commands: a template mesh, a fit of label files, the shipped sample fitted."""

from __future__ import annotations

import json
import os
import sys

from .common import add_label_flags, add_option_flags, check_out, is_biv, label_values, nifti_inputs, options_from_args


def _cmd_template(args) -> int:
    from ..io.meshes import write_mesh
    from ..lv.template import lv_template
    from ..geometry.topology import mesh_report

    check_out(args.out, "file", args.force)
    if args.kind == "biv":
        from ..biv.template import biv_template

        b = biv_template(args.faces, args.faces)
        V, F, reg = b.mesh()
        extra = {"lv_faces": b.lv.n_faces, "rv_faces": b.rv.n_faces,
                 "rv_cavity_ml": round(mesh_report(b.rv.V, b.rv.F).signed_volume / 1000.0, 2)}
        lv_r = mesh_report(b.lv.V, b.lv.F)
    else:
        t = lv_template(args.faces)
        V, F, reg, extra, lv_r = t.V, t.F, t.vertex_regions, {}, None
    write_mesh(args.out, V, F, {"region": reg} if args.out.lower().endswith(".ply") else None, force=args.force)
    from ..geometry import good_angle_ratio

    r = lv_r or mesh_report(V, F)
    info = {
        "out": args.out,
        "kind": args.kind,
        "vertices": int(V.shape[0]),
        "faces": int(F.shape[0]),
        "gar": round(good_angle_ratio(V, F), 4),
        "watertight": r.watertight and mesh_report(V, F).closed,
        "genus": r.genus,
        "myocardial_volume_ml": round(r.signed_volume / 1000.0, 2),
        **extra,
    }
    if args.json:
        print(json.dumps(info))
    else:
        print(f"wrote {args.out}: {info['vertices']} vertices, {info['faces']} faces, GAR {info['gar']:.4f}, "
              f"watertight {info['watertight']}, genus {info['genus']}, wall volume {info['myocardial_volume_ml']} ml")
    return 0


def _print_summary(report, out, seconds, truth_dice=None):
    d = report["dice"]
    v = report["volumes"]
    files = ["mesh.ply", "report.json", "params.npz", "overlay.png", "report.html"] + (
        ["render.png"] if "render" in report["outputs"] else [])
    print(f"wrote {out}/ ({', '.join(files)})")
    if report["outputs"].get("render_note"):
        print(f"  render.png drawn with matplotlib: {report['outputs']['render_note']}", file=sys.stderr)
    print(f"  Dice on the labelled points: {d['overall']:.4f}  per input: "
          + ", ".join(f"{k} {x:.4f}" for k, x in d["per_input"].items() if x is not None))
    if truth_dice is not None:
        print(f"  3-D Dice against the dense truth: {truth_dice:.4f}")
    print(f"  GAR {report['gar']:.4f}, watertight {report['mesh']['watertight']}, "
          f"{report['mesh']['vertices']} vertices, {report['mesh']['faces']} faces")
    print(f"  myocardial volume {v['myocardium_ml']:.1f} ml"
          + (f", cavity {v['cavity_ml']:.1f} ml" if "cavity_ml" in v else ""))
    print(f"  {report['evaluations']} objective evaluations: "
          + ", ".join(f"{st['name']} {st['n_evals']}" for st in report["stages"])
          + f"; converged {report['converged']} (code {report['optimizer_code']})")
    print(f"  time {seconds:.1f} s")


def run_fit(inputs, options, out, force, truth=None, render=False, corrected=False, biv=False):
    """Read the inputs, fit (both ventricles with ``biv``), write the fit folder and print its summary."""
    import time

    from ..io.volumes import read_label_volumes

    t0 = time.perf_counter()
    check_out(out, "folder", force)
    volumes = read_label_volumes(nifti_inputs(inputs))
    if biv:
        from ..biv import fit_biv as fit
    else:
        from ..fitting import fit_labels as fit
    result = fit(volumes, options)
    for w in result.warnings:
        print(f"meshrecon: warning: {w}", file=sys.stderr)
    if biv:
        from ..outputs.biv import write_biv_outputs

        _print_biv_summary(write_biv_outputs(result, volumes, out, force=force), out, time.perf_counter() - t0)
        return 0
    from ..outputs.fit import write_fit_outputs

    report = write_fit_outputs(result, volumes, out, force=force, render=render, corrected=corrected)
    truth_dice = None
    if truth is not None:
        from ..evaluation.metrics import mesh_dice

        truth_dice = mesh_dice(result.V, result.F, truth, options.myo)
    _print_summary(report, out, time.perf_counter() - t0, truth_dice)
    return 0


def _print_biv_summary(rep: dict, out, seconds: float) -> None:
    v, th = rep["volumes"], rep["thickness_mm"]
    print(f"wrote {out}/ (mesh.ply, lv_myocardium.ply, lv_endo.ply, rv_endo.ply, epi.ply, report.json, params.npz, "
          "overlay.png, report.html)")
    print(f"  Dice on the labelled points: LV myocardium {rep['lv']['dice']['overall']:.3f}, RV cavity "
          f"{rep['rv']['dice']:.3f}; GAR LV {rep['lv']['gar']:.3f}, RV {rep['rv']['mesh']['gar']:.3f}")
    print(f"  LV cavity {v['lv_cavity_ml']:.1f} ml, LV myocardium {v['lv_myocardium_ml']:.1f} ml, RV cavity "
          f"{v['rv_cavity_ml']:.1f} ml; septum {th['septum_median']:.1f} mm (median), RV free wall "
          f"{th['rv_free_wall']:.1f} mm ({'fitted' if th['rv_free_wall_fitted'] else 'prior'})")
    print(f"  time {seconds:.1f} s (LV {rep['seconds']['lv']:.1f} s, RV {rep['seconds']['rv']:.1f} s)")


def _cmd_fit(args) -> int:
    myo, cavity, rv = label_values(args)
    biv = is_biv(args, rv, "fit")
    if biv:
        args.template = "biv"
    options = options_from_args(args, FIT_FLAGS, myo=myo, cavity=cavity, rv=rv, progress=not args.quiet)
    return run_fit(args.inputs, options, args.out, args.force, render=args.render, corrected=args.write_corrected,
                    biv=biv)


def _cmd_demo(args) -> int:
    from ..fitting import FitOptions
    from ..lv.sample_data import sample_paths

    paths = sample_paths()
    out = args.out
    if out is None:
        out, k = "meshrecon-demo", 1
        while os.path.exists(out):
            k += 1
            out = f"meshrecon-demo-{k}"
    print(f"meshrecon demo: fitting the shipped end-diastole sample ({os.path.basename(paths['ed_sax'])}: "
          "5 short-axis slices) -> " + out)
    options = FitOptions(myo=2, cavity=1, rv=3, progress=not args.quiet)
    from ..io.volumes import read_labels

    truth = read_labels(paths["ed_dense_truth"])
    return run_fit([paths["ed_sax"]], options, out, args.force, truth=truth, render=not args.no_render)


def register_template(sub) -> None:
    """The ``template`` sub-command's arguments."""
    from ..lv.template import MAX_FACES
    from ..lv.template import MIN_FACES

    t = sub.add_parser("template", help="write the canonical LV myocardium (or biventricular) template mesh")
    t.add_argument("--kind", choices=("lv", "biv"), default="lv",
                   help="lv: the LV myocardium (default); biv: the LV myocardium and the closed RV cavity beside it "
                        "(per-vertex regions 0-5 in a .ply)")
    t.add_argument("--faces", type=int, default=4000,
                   help=f"approximate face count ({MIN_FACES}..{MAX_FACES}; default 4000; with --kind biv, of each "
                        "of the two surfaces, up to 8000)")
    t.add_argument("--out", required=True, help="output mesh file (.ply keeps vertex regions; .obj, .off, .stl)")
    t.add_argument("--force", action="store_true", help="overwrite an existing output file")
    t.add_argument("--json", action="store_true", help="print the summary as JSON")
    t.set_defaults(func=_cmd_template)


#: The FitOptions fields ``fit`` sets by flag (their flags and help come from the options' schema).
FIT_FLAGS = ("rv_myo", "template", "faces", "modes", "model", "base", "rv_wall_mm", "thickness_mm", "cavity_volume_ml",
             "myocardial_volume_ml", "shifts", "shift_sigma_mm", "shift_lax", "optimizer", "occupancy", "seed",
             "max_points", "margin_mm", "allow_border", "check", "spacing_range_mm")


def register_fit(sub) -> None:
    """The ``fit`` sub-command's arguments."""
    f = sub.add_parser("fit", help="fit the template to label volumes (NIfTI) and write mesh, report, overlay")
    f.add_argument("inputs", nargs="+", metavar="INPUT", help="label files (.nii/.nii.gz) in one world frame")
    add_label_flags(f)
    add_option_flags(f, FIT_FLAGS)
    f.add_argument("--write-corrected", action="store_true",
                   help="also write the inputs moved by their estimated shifts (corrected/*.nii.gz)")
    f.add_argument("--quiet", action="store_true", help="no progress bars")
    f.add_argument("--force", action="store_true", help="replace an existing output folder")
    f.add_argument("--render", action="store_true",
                   help="also write render.png (Open3D off-screen; matplotlib if unavailable)")
    f.add_argument("--out", required=True, help="output folder")
    f.set_defaults(func=_cmd_fit)


def register_demo(sub) -> None:
    """The ``demo`` sub-command's arguments."""
    d = sub.add_parser("demo", help="fit the shipped end-diastole sample end to end")
    d.add_argument("--out", help="output folder (default: a new ./meshrecon-demo*)")
    d.add_argument("--quiet", action="store_true", help="no progress bars")
    d.add_argument("--force", action="store_true", help="replace an existing output folder")
    d.add_argument("--no-render", action="store_true", help="skip render.png (the Open3D off-screen picture)")
    d.set_defaults(func=_cmd_demo)
