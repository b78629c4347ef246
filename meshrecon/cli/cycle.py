"""The ``cycle`` command: every frame of cine label files fitted (one ventricle or both)."""

from __future__ import annotations

import os
import sys

import numpy as np

from .common import (
    add_label_flags, check_out, label_values, nifti_inputs, named_for_the_command_line, add_option_flags, options_from_args, is_biv)


#: The FitOptions fields ``cycle`` sets by flag, for every frame (flags and help from the options' schema).
CYCLE_FLAGS = ("rv_myo", "faces", "modes", "base", "thickness_mm", "shifts", "shift_sigma_mm", "seed", "max_points",
               "allow_border", "check", "spacing_range_mm")


def _cmd_cycle(args) -> int:
    import time

    from ..cycle import fit_cycle
    from ..outputs.cycle import write_cycle_outputs
    from ..io.cine import frames_text, read_cine_inputs, select_frames

    t0 = time.perf_counter()
    myo, cavity, rv = label_values(args)
    options = options_from_args(args, CYCLE_FLAGS, myo=myo, cavity=cavity, rv=rv)
    biv = is_biv(args, rv, "cycle")
    if not (np.isfinite(args.smoothness) and args.smoothness >= 0):
        raise ValueError(f"--smoothness: expected a weight >= 0 (0: no temporal smoothness), got {args.smoothness:g}")
    if args.volume_band is not None and not (np.isfinite(args.volume_band) and 0 < args.volume_band < 50):
        raise ValueError(f"--volume-band: expected a band in per cent, above 0 and below 50, got {args.volume_band:g}")
    if args.ed is not None and args.ed == args.es:
        raise ValueError(f"--ed and --es: both are frame {args.ed}; end-diastole and end-systole are two frames")
    out = check_out(args.out, "folder", args.force)
    views = read_cine_inputs(nifti_inputs(args.inputs))
    frames = select_frames(len(views[0]), args.frames)
    for name in ("ed", "es"):
        v = getattr(args, name)
        if v is not None and v not in frames:
            raise ValueError(f"--{name}: frame {v} is not among the selected frames ({frames_text(frames)})")
    step = next((v.time_step_ms for v in views if v.time_step_ms), None)
    if not args.quiet:
        print(f"meshrecon cycle: {len(frames)} of {len(views[0])} frames ({frames_text(frames)}) of {len(views)} "
              "view(s): " + ", ".join(os.path.basename(v.source) for v in views), file=sys.stderr)

    def progress(k, n, r):
        if not args.quiet:  # the full report (Open3D's self-intersection test included) is made once, at the end
            print(f"  frame {frames[k]} ({k + 1}/{n}): {sum(st['n_evals'] for st in r.stages)} evaluations, "
                  f"{r.seconds:.1f} s, Dice {r.dice_on_samples()['overall']:.3f}", file=sys.stderr)
        for w in r.warnings:
            if not w.startswith("shifts: no long-axis reference"):
                print(f"meshrecon: warning: frame {frames[k]}: {w}", file=sys.stderr)

    cycle_args = dict(frames=frames, ed=args.ed, es=args.es, time_step_ms=step, progress=progress, joint=not args.no_joint,
                      periodic=args.periodic, smoothness_weight=args.smoothness, volume_band_pct=args.volume_band)
    try:
        if biv:
            from ..biv.cycle import fit_biv_cycle
            from ..outputs.biv import write_biv_cycle_outputs

            lv_progress = cycle_args.pop("progress")

            def rv_progress(k, n, rv):
                if not args.quiet:
                    print(f"  RV frame {frames[k]} ({k + 1}/{n}): {sum(st['n_evals'] for st in rv.stages)} evaluations, "
                          f"{rv.seconds:.1f} s", file=sys.stderr)

            result = fit_biv_cycle(views, options, progress=rv_progress, lv_progress=lv_progress, **cycle_args)
        else:
            result = fit_cycle(views, options, **cycle_args)
    except ValueError as exc:
        raise named_for_the_command_line(exc) from None
    if not args.quiet:
        for note in result.notes if not biv else result.lv.notes:
            if note.startswith("joint refinement"):
                print(f"  {note}", file=sys.stderr)
    if biv:
        rep = write_biv_cycle_outputs(result, out, force=args.force, animation=not args.no_animation)
    else:
        rep = write_cycle_outputs(result, out, force=args.force, animation=not args.no_animation)
    bad = [row for row in rep["frames"] if row["self_intersections"]]
    if bad:
        print("meshrecon cycle: warning: the fitted surface intersects itself in frame(s) "
              + ", ".join(f"{row['frame']} ({row['self_intersections']} triangle pairs)" for row in bad)
              + "; their volumes are unreliable there, and no tetrahedral mesh can follow them (report.json "
              "'self_intersecting_frames')", file=sys.stderr)
    print(f"wrote {out}/ (frames/mesh_*.ply, cycle.npz, curves.csv, curves.png, report.json, report.html"
          + (", animation.gif" if not args.no_animation else "") + ")")
    print(f"  ED frame {rep['ed_frame']}, ES frame {rep['es_frame']}: EDV {rep['edv_ml']:.1f} ml, ESV {rep['esv_ml']:.1f} ml, "
          f"SV {rep['sv_ml']:.1f} ml, EF {rep['ef_pct']:.1f} %")
    if biv:
        r = rep["rv"]
        print(f"  RV: RVEDV {r['rvedv_ml']:.1f} ml (frame {r['rv_ed_frame']}), RVESV {r['rvesv_ml']:.1f} ml (frame "
              f"{r['rv_es_frame']}), RVSV {r['rvsv_ml']:.1f} ml, RVEF {r['rvef_pct']:.1f} %, free-wall GLS "
              f"{r['rv_gls_pct']:.1f} %; frames/rv_*.ply, rv_cycle.npz")
    print(f"  peak GLS {rep['gls_pct']:.1f} %, peak GCS {rep['gcs_pct']:.1f} % (endocardial); myocardial volume varies "
          f"{rep['myocardium_ml_range_pct']:.1f} % over the cycle")
    print(f"  {rep['evaluations']} objective evaluations, time {time.perf_counter() - t0:.1f} s")
    return 0


def register_cycle(sub) -> None:
    """The ``cycle`` sub-command's arguments."""
    from ..cycle.fit import JOINT_SMOOTHNESS

    cy = sub.add_parser("cycle", help="fit every frame of cine (4-D) label files: meshes, volume and strain curves")
    cy.add_argument("inputs", nargs="+", metavar="INPUT",
                    help="4-D label files (x, y, z, t), one per view (short axis, long axis), same frame count; "
                         "or 3-D files of one view in time order")
    add_label_flags(cy)
    cy.add_argument("--frames", metavar="SPEC", help="frames to fit: start:stop:step (e.g. 0:50:2) or a,b,c (default all)")
    cy.add_argument("--ed", type=int, help="end-diastole frame (default: frame 0 if its fitted cavity is within 2 %% "
                                           "of the largest, else the largest)")
    cy.add_argument("--es", type=int, help="end-systole frame (default: the smallest fitted cavity)")
    cy.add_argument("--template", choices=("lv", "biv"), default="lv",
                    help="lv: the LV myocardium (default); biv: also the RV cavity in every frame (needs the RV label: "
                         "--rv or a --preset): RV volume curve, RVEDV, RVESV, RVEF, RV free-wall GLS")
    add_option_flags(cy, CYCLE_FLAGS)
    cy.add_argument("--no-joint", action="store_true",
                    help="fit frame by frame only (no joint refinement of all frames with temporal smoothness)")
    cy.add_argument("--periodic", action="store_true",
                    help="the frames cover one whole cycle: the temporal smoothness wraps from the last to the first")
    cy.add_argument("--smoothness", type=float, default=JOINT_SMOOTHNESS,
                    help=f"weight of the temporal smoothness in the joint refinement (default {JOINT_SMOOTHNESS:g}; 0: none)")
    cy.add_argument("--volume-band", type=float, metavar="PCT",
                    help="hold every frame's myocardial volume within PCT %% of the cycle's mean by MMA constraints in "
                         "the joint refinement (default: a penalty)")
    cy.add_argument("--no-animation", action="store_true", help="do not write animation.gif")
    cy.add_argument("--quiet", action="store_true", help="no per-frame progress")
    cy.add_argument("--force", action="store_true", help="replace an existing output folder")
    cy.add_argument("--out", required=True, help="output folder")
    cy.set_defaults(func=_cmd_cycle)
