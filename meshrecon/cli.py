"""The ``meshrecon`` command line."""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["main", "build_parser"]


def _cmd_template(args) -> int:
    from .io.meshes import write_mesh
    from .templates import lv_template
    from .topology import mesh_report

    t = lv_template(args.faces)
    write_mesh(args.out, t.V, t.F, {"region": t.vertex_regions} if args.out.lower().endswith(".ply") else None,
               force=args.force)
    r = mesh_report(t.V, t.F)
    info = {
        "out": args.out,
        "vertices": t.n_vertices,
        "faces": t.n_faces,
        "gar": round(t.good_angle_ratio(), 4),
        "watertight": r.watertight,
        "genus": r.genus,
        "myocardial_volume_ml": round(r.signed_volume / 1000.0, 2),
    }
    if args.json:
        print(json.dumps(info))
    else:
        print(f"wrote {args.out}: {info['vertices']} vertices, {info['faces']} faces, GAR {info['gar']:.4f}, "
              f"watertight {info['watertight']}, genus {info['genus']}, wall volume {info['myocardial_volume_ml']} ml")
    return 0


def _labels(args):
    from .fit import PRESETS

    myo, cavity, rv = PRESETS[args.preset] if args.preset else (None, None, None)
    myo = args.myo if args.myo is not None else myo
    cavity = args.cavity if args.cavity is not None else cavity
    rv = args.rv if args.rv is not None else rv
    if myo is None:
        raise ValueError("--myo: the myocardium label value is required (or give --preset)")
    return myo, cavity, rv


def _print_summary(report, out, seconds, truth_dice=None):
    d = report["dice"]
    v = report["volumes"]
    print(f"wrote {out}/ (mesh.ply, report.json, params.npz, overlay.png)")
    print(f"  Dice on the labelled points: {d['overall']:.4f}  per input: "
          + ", ".join(f"{k} {x:.4f}" for k, x in d["per_input"].items() if x is not None))
    if truth_dice is not None:
        print(f"  3-D Dice against the dense truth: {truth_dice:.4f}")
    print(f"  GAR {report['gar']:.4f}, watertight {report['mesh']['watertight']}, "
          f"{report['mesh']['vertices']} vertices, {report['mesh']['faces']} faces")
    print(f"  myocardial volume {v['myocardium_ml']:.1f} ml" + (f", cavity {v['cavity_ml']:.1f} ml" if "cavity_ml" in v else ""))
    print(f"  {report['evaluations']} objective evaluations: "
          + ", ".join(f"{st['name']} {st['n_evals']}" for st in report["stages"])
          + f"; converged {report['converged']} (code {report['optimizer_code']})")
    print(f"  time {seconds:.1f} s")


def _run_fit(inputs, options, out, force, truth=None):
    import time

    from .fit import fit_labels
    from .io.volumes import read_label_volumes
    from .outputs import write_fit_outputs

    import os

    t0 = time.perf_counter()
    if os.path.exists(out) and not force:  # fail before the work, not after
        raise FileExistsError(f"{out}: exists; pass --force to replace it")
    volumes = read_label_volumes(inputs)
    result = fit_labels(volumes, options)
    report = write_fit_outputs(result, volumes, out, force=force)
    truth_dice = None
    if truth is not None:
        from .metrics import mesh_dice

        truth_dice = mesh_dice(result.V, result.F, truth, options.myo)
    _print_summary(report, out, time.perf_counter() - t0, truth_dice)
    return 0


def _cmd_fit(args) -> int:
    from .fit import FitOptions

    myo, cavity, rv = _labels(args)
    options = FitOptions(myo=myo, cavity=cavity, rv=rv, template=args.template, faces=args.faces, modes=args.modes,
                         optimizer=args.optimizer, occupancy=args.occupancy, seed=args.seed,
                         allow_border=args.allow_border, progress=not args.quiet, model=args.model)
    return _run_fit(args.inputs, options, args.out, args.force)


def _cmd_demo(args) -> int:
    import os

    from .fit import FitOptions
    from .samples import sample_paths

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
    from .io.volumes import read_labels

    truth = read_labels(paths["ed_dense_truth"])
    return _run_fit([paths["ed_sax"]], options, out, args.force, truth=truth)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .templates import MAX_FACES, MIN_FACES

    p = argparse.ArgumentParser(
        prog="meshrecon",
        description="Smooth, watertight template meshes of anatomy from segmentation labels (units: mm, world frame).",
    )
    p.add_argument("--version", action="version", version=f"meshrecon {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    t = sub.add_parser("template", help="write the canonical LV myocardium template mesh")
    t.add_argument("--faces", type=int, default=4000, help=f"approximate face count ({MIN_FACES}..{MAX_FACES}; default 4000)")
    t.add_argument("--out", required=True, help="output mesh file (.ply keeps vertex regions; .obj, .off, .stl)")
    t.add_argument("--force", action="store_true", help="overwrite an existing output file")
    t.add_argument("--json", action="store_true", help="print the summary as JSON")
    t.set_defaults(func=_cmd_template)

    f = sub.add_parser("fit", help="fit the template to label volumes (NIfTI) and write mesh, report, overlay")
    f.add_argument("inputs", nargs="+", metavar="INPUT", help="label files (.nii/.nii.gz) in one world frame")
    f.add_argument("--myo", type=int, help="myocardium label value")
    f.add_argument("--cavity", type=int, help="LV cavity label value (orientation and volumes)")
    f.add_argument("--rv", type=int, help="right-ventricle label value (septal orientation)")
    f.add_argument("--preset", choices=["acdc", "ukbb", "mmwhs"], help="label values of a public dataset")
    f.add_argument("--template", default="lv", help="'lv' (canonical, default) or a mesh file (.ply .obj .off .stl)")
    f.add_argument("--faces", type=int, default=2000, help="face count of the canonical template (default 2000)")
    f.add_argument("--modes", type=int, default=49, help="GHD modes in the last stages (default 49)")
    f.add_argument("--model", choices=["ghd", "coord"], default="ghd", help="deformation model (coord: vertex-wise baseline)")
    f.add_argument("--optimizer", choices=["lbfgs", "mma", "scipy"], default="lbfgs",
                   help="nlopt L-BFGS (default), nlopt MMA with a real minimum-thickness constraint, scipy L-BFGS-B")
    f.add_argument("--occupancy", choices=["sdf", "vertex", "face"], default="sdf",
                   help="occupancy model of the data term (default sdf; vertex/face: the paper's quadratures)")
    f.add_argument("--seed", type=int, default=0, help="seed of the point subsampling (default 0)")
    f.add_argument("--allow-border", action="store_true", help="fit even if the myocardium touches the image border")
    f.add_argument("--quiet", action="store_true", help="no progress bars")
    f.add_argument("--force", action="store_true", help="replace an existing output folder")
    f.add_argument("--out", required=True, help="output folder")
    f.set_defaults(func=_cmd_fit)

    d = sub.add_parser("demo", help="fit the shipped end-diastole sample end to end")
    d.add_argument("--out", help="output folder (default: a new ./meshrecon-demo*)")
    d.add_argument("--quiet", action="store_true", help="no progress bars")
    d.add_argument("--force", action="store_true", help="replace an existing output folder")
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, FileNotFoundError, FileExistsError, RuntimeError, FloatingPointError) as exc:
        print(f"meshrecon {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"meshrecon {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
