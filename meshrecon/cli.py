"""The ``meshrecon`` command line."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys

import numpy as np

__all__ = ["main", "build_parser", "Interrupted"]


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM received: unwinds like Ctrl-C, so every clean-up path runs."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_RECEIVED: list = []


def _on_signal(signum, frame):
    # the first signal unwinds; further ones are ignored so the clean-up itself is not cut short
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    _RECEIVED.append(signum)
    raise Interrupted(signum)


def _check_out(path, kind, force, name="--out"):
    """Fail before the work, not after: the output must be writable (see io.atomic.check_output)."""
    from .io.atomic import check_output

    return check_output(path, kind=kind, force=force, name=name)


def _cmd_template(args) -> int:
    from .io.meshes import write_mesh
    from .lv.template import lv_template
    from .geometry.topology import mesh_report

    _check_out(args.out, "file", args.force)
    if args.kind == "biv":
        from .biv.template import biv_template

        b = biv_template(args.faces, args.faces)
        V, F, reg = b.mesh()
        extra = {"lv_faces": b.lv.n_faces, "rv_faces": b.rv.n_faces,
                 "rv_cavity_ml": round(mesh_report(b.rv.V, b.rv.F).signed_volume / 1000.0, 2)}
        lv_r = mesh_report(b.lv.V, b.lv.F)
    else:
        t = lv_template(args.faces)
        V, F, reg, extra, lv_r = t.V, t.F, t.vertex_regions, {}, None
    write_mesh(args.out, V, F, {"region": reg} if args.out.lower().endswith(".ply") else None, force=args.force)
    from .geometry import good_angle_ratio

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


def _labels(args):
    from .fitting import PRESETS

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
    print(f"  myocardial volume {v['myocardium_ml']:.1f} ml" + (f", cavity {v['cavity_ml']:.1f} ml" if "cavity_ml" in v else ""))
    print(f"  {report['evaluations']} objective evaluations: "
          + ", ".join(f"{st['name']} {st['n_evals']}" for st in report["stages"])
          + f"; converged {report['converged']} (code {report['optimizer_code']})")
    print(f"  time {seconds:.1f} s")


def _run_fit(inputs, options, out, force, truth=None, render=False, corrected=False, biv=False):
    import time

    from .io.volumes import read_label_volumes

    t0 = time.perf_counter()
    _check_out(out, "folder", force)
    volumes = read_label_volumes(_nifti_inputs(inputs))
    if biv:
        from .biv import fit_biv as fit
    else:
        from .fitting import fit_labels as fit
    result = fit(volumes, options)
    for w in result.warnings:
        print(f"meshrecon: warning: {w}", file=sys.stderr)
    if biv:
        from .biv.outputs import write_biv_outputs

        _print_biv_summary(write_biv_outputs(result, volumes, out, force=force), out, time.perf_counter() - t0)
        return 0
    from .outputs.fit import write_fit_outputs

    report = write_fit_outputs(result, volumes, out, force=force, render=render, corrected=corrected)
    truth_dice = None
    if truth is not None:
        from .evaluation.metrics import mesh_dice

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


def _nifti_inputs(paths, option="INPUT"):
    """The command line reads NIfTI only: a ``.npy`` has no voxel size or orientation."""
    for p in paths:
        if str(p).lower().endswith(".npy"):
            raise ValueError(f"{option} {p}: a .npy array carries no voxel size or orientation; the command line "
                             "reads NIfTI (.nii, .nii.gz) label files. Save it as NIfTI with its affine "
                             "(meshrecon.io.write_labels), or fit from Python with read_labels(path, spacing=...)")
    return paths


#: FitOptions fields and the command-line options that set them: a refused value is reported
#: under the option's name, not the Python field's.
_OPTION_OF_FIELD = {"faces": "--faces", "modes": "--modes", "max_points": "--points", "seed": "--seed",
                    "spacing_range_mm": "--spacing-range", "shift_sigma_mm": "--shift-sigma", "template": "--template",
                    "optimizer": "--optimizer", "occupancy": "--occupancy", "model": "--model", "shifts": "--shifts",
                    "base": "--base", "smoothness_weight": "--smoothness", "volume_band_pct": "--volume-band",
                    "ed": "--ed", "es": "--es", "ed and es": "--ed and --es", "labels": "--myo, --cavity and --rv", "rv_wall_mm": "--rv-wall"}


def _named_for_the_command_line(exc):
    """``exc`` (a ValueError) re-raised with its leading Python field name replaced by the CLI option."""
    text = str(exc)
    head, sep, rest = text.partition(": ")
    if sep and head in _OPTION_OF_FIELD:
        return type(exc)(f"{_OPTION_OF_FIELD[head]}: {rest}")
    return exc


def _fit_options(**kw):
    from .fitting import FitOptions

    try:
        return FitOptions(**kw)
    except ValueError as exc:
        raise _named_for_the_command_line(exc) from None


def _is_biv(args, rv, what: str) -> bool:
    """Whether ``args`` ask for both ventricles (``--template biv``), with the labels that needs."""
    biv = args.template == "biv"
    if biv and rv is None:
        raise ValueError(f"--template biv: the biventricular {what} needs the RV cavity's label value; give --rv V or "
                         "a --preset")
    if not biv and args.rv_myo is not None:
        raise ValueError(f"--rv-myo: the RV myocardium is fitted by the biventricular {what}; add --template biv")
    return biv


def _cmd_fit(args) -> int:
    myo, cavity, rv = _labels(args)
    biv = _is_biv(args, rv, "fit")
    options = _fit_options(myo=myo, cavity=cavity, rv=rv, rv_myo=args.rv_myo, rv_wall_mm=tuple(args.rv_wall),
                           template="biv" if biv else args.template, faces=args.faces,
                           modes=args.modes, max_points=args.points, optimizer=args.optimizer,
                           occupancy=args.occupancy, seed=args.seed, allow_border=args.allow_border,
                           progress=not args.quiet, model=args.model, check=not args.skip_checks,
                           spacing_range_mm=tuple(args.spacing_range), shifts=args.shifts,
                           shift_sigma_mm=args.shift_sigma, shift_lax=args.shift_lax, base=args.base)
    return _run_fit(args.inputs, options, args.out, args.force, render=args.render, corrected=args.write_corrected,
                    biv=biv)


def _cmd_cycle(args) -> int:
    import time

    from .cycle import fit_cycle
    from .outputs.cycle import write_cycle_outputs
    from .io.cine import frames_text, read_cine_inputs, select_frames

    t0 = time.perf_counter()
    myo, cavity, rv = _labels(args)
    options = _fit_options(myo=myo, cavity=cavity, rv=rv, rv_myo=args.rv_myo, faces=args.faces, modes=args.modes,
                           seed=args.seed, shifts=args.shifts, check=not args.skip_checks)
    biv = _is_biv(args, rv, "cycle")
    if not (np.isfinite(args.smoothness) and args.smoothness >= 0):
        raise ValueError(f"--smoothness: expected a weight >= 0 (0: no temporal smoothness), got {args.smoothness:g}")
    if args.volume_band is not None and not (np.isfinite(args.volume_band) and 0 < args.volume_band < 50):
        raise ValueError(f"--volume-band: expected a band in per cent, above 0 and below 50, got {args.volume_band:g}")
    if args.ed is not None and args.ed == args.es:
        raise ValueError(f"--ed and --es: both are frame {args.ed}; end-diastole and end-systole are two frames")
    out = _check_out(args.out, "folder", args.force)
    views = read_cine_inputs(_nifti_inputs(args.inputs))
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
            from .biv.cycle import fit_biv_cycle
            from .biv.outputs import write_biv_cycle_outputs

            lv_progress = cycle_args.pop("progress")

            def rv_progress(k, n, rv):
                if not args.quiet:
                    print(f"  RV frame {frames[k]} ({k + 1}/{n}): {sum(st['n_evals'] for st in rv.stages)} evaluations, "
                          f"{rv.seconds:.1f} s", file=sys.stderr)

            result = fit_biv_cycle(views, options, progress=rv_progress, lv_progress=lv_progress, **cycle_args)
        else:
            result = fit_cycle(views, options, **cycle_args)
    except ValueError as exc:
        raise _named_for_the_command_line(exc) from None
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
        print(f"meshrecon cycle: warning: the fitted surface intersects itself in frame(s) "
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


def _cmd_demo(args) -> int:
    from .fitting import FitOptions
    from .lv.sample_data import sample_paths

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
    return _run_fit([paths["ed_sax"]], options, out, args.force, truth=truth, render=not args.no_render)


def _cmd_render(args) -> int:
    from .io.meshes import read_mesh
    from .viz.offscreen import field_colour_map, render_png

    _check_out(args.out, "file", True)
    mesh = read_mesh(args.mesh)
    field = None
    if args.field is not None:
        if args.field not in mesh.vertex_attributes:
            have = ", ".join(sorted(mesh.vertex_attributes)) or "none"
            raise ValueError(f"--field: {args.mesh} has no vertex property {args.field!r} (it has: {have})")
        field = mesh.vertex_attributes[args.field]
    import time

    views = args.views
    cmap, clim = field_colour_map(field, args.cmap)
    t0 = time.perf_counter()
    how = render_png(mesh.V, mesh.F, args.out, field=field, cmap=cmap, clim=clim, views=views, width=args.size[0],
                     height=args.size[1], backend=args.backend)
    seconds = time.perf_counter() - t0
    if "note" in how:
        print(f"meshrecon render: falling back to matplotlib: {how['note']}", file=sys.stderr)
    if how["backend"] == "open3d":
        print(f"wrote {args.out} (Open3D, {len(views)} view(s) of {args.size[0]} x {args.size[1]}, {seconds:.1f} s)")
    else:
        print(f"wrote {args.out} (matplotlib, {len(views)} view(s), {seconds:.1f} s)")
    return 0


def _view(text: str) -> tuple:
    parts = text.split(",")
    try:
        if len(parts) == 2:
            return tuple(float(x) for x in parts)
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected ELEVATION,AZIMUTH in degrees (e.g. 15,-60), got {text!r}")


def _write_json_or_print(obj, out=None):
    from .io.atomic import json_safe

    text = json.dumps(json_safe(obj), indent=2, allow_nan=False)
    if out:
        from .io.atomic import atomic_path

        with atomic_path(out) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
    print(text)


def _cmd_evaluate(args) -> int:
    from .io.meshes import read_mesh
    from .io.volumes import read_label_volumes, read_labels
    from .evaluation.metrics import evaluation_report

    if args.json:
        _check_out(args.json, "file", True, "--json")
    mesh = read_mesh(args.mesh)
    truth = read_labels(_nifti_inputs([args.truth], "--truth")[0])
    truth.mask(args.label)  # a clear error if the label is absent
    slices = read_label_volumes(_nifti_inputs(args.slices, "--slices")) if args.slices else None
    rep = evaluation_report(mesh.V, mesh.F, truth, args.label, slices=slices, n_points=args.points, seed=args.seed)
    for note in rep.get("notes", []):
        print(f"meshrecon evaluate: warning: {note}", file=sys.stderr)
    rep.update({"mesh": args.mesh, "truth": args.truth, "label": args.label})
    _write_json_or_print(rep, args.json)
    return 0


def _cmd_baseline(args) -> int:
    from .evaluation.baselines import marching_cubes_mesh, taubin_smooth
    from .io.meshes import write_mesh
    from .io.volumes import read_label_volumes

    if args.method == "coord":
        from .fitting import FitOptions

        myo, cavity, rv = _labels(args)
        options = _fit_options(myo=myo, cavity=cavity, rv=rv, model="coord", progress=not args.quiet)
        return _run_fit(args.inputs, options, args.out, args.force)
    myo, _, _ = _labels(args)
    _check_out(args.out, "file", args.force)
    vols = read_label_volumes(_nifti_inputs(args.inputs))
    stack = max(vols, key=lambda v: int(np.prod(v.shape)))
    V, F = marching_cubes_mesh(stack, myo)
    if args.smooth:
        V, F = taubin_smooth(V, F, iterations=args.iterations)
    write_mesh(args.out, V, F, force=args.force)
    from .evaluation.metrics import mesh_quality

    q = mesh_quality(V, F)
    print(f"wrote {args.out}: marching cubes{' + Taubin' if args.smooth else ''} of {stack.name}, "
          f"{q['vertices']} vertices, {q['faces']} faces, GAR {q['gar']:.4f}, genus {q['genus']}")
    return 0


def _cmd_clinical(args) -> int:
    from .lv.clinical import clinical_measures
    from .outputs.folder import read_fit_folder

    if args.csv:
        _check_out(args.csv, "file", args.force, "--csv")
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
        from .biv.function import rv_clinical

        out.update(rv_clinical(ed, es))
    if frames is None:
        out["strain_unavailable"] = "the fits do not record a canonical template, whose frames give the directions"
    if args.csv:
        from .io.atomic import atomic_path

        with atomic_path(args.csv, force=args.force) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(",".join(out) + "\n" + ",".join(str(v) for v in out.values()) + "\n")
    _write_json_or_print(out)
    return 0


def _cmd_benchmark(args) -> int:
    from .evaluation.comparison import comparison_rows, rows_to_markdown, write_table

    if args.real is not None:
        from .evaluation.real import run_real_benchmark

        for row in run_real_benchmark(args.real, args.real_cases, ablations=not args.no_ablations,
                                      shift_rms=tuple(args.shift_rms), seeds=tuple(args.seeds)):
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


def _cmd_volume(args) -> int:
    import time

    from .volume.build import is_cycle_folder, volume_from_fit, volume_of_cycle, write_volume_outputs

    t0 = time.perf_counter()
    out = _check_out(args.out, "folder", args.force)
    source = os.fspath(args.source)
    if not os.path.exists(source):
        raise ValueError(f"{source}: no such fit folder, cycle folder or mesh file")
    formats = ["vtu", "xdmf", "carp"] if "all" in args.format else list(dict.fromkeys(args.format))
    angles = {"alpha_endo": args.alpha_endo, "alpha_epi": args.alpha_epi, "beta_endo": args.beta_endo,
              "beta_epi": args.beta_epi}
    cycle = is_cycle_folder(source)
    if args.exclude_frames and not cycle:
        raise ValueError(f"--exclude-frames: {source} is not a cycle folder (no cycle.npz); the option is for cycles")
    try:
        if cycle:
            result = volume_of_cycle(source, edge_mm=args.edge, fibres=args.fibres, exclude_frames=args.exclude_frames,
                                     **angles)
        else:
            result = volume_from_fit(source, edge_mm=args.edge, fibres=args.fibres, **angles)
    except ImportError as exc:
        raise RuntimeError(str(exc)) from None
    rep = write_volume_outputs(result, out, formats=formats, force=args.force)
    q = rep["quality"]
    print(f"wrote {out}/ ({', '.join(rep['files'][:6])}{', ...' if len(rep['files']) > 6 else ''}; volume.json)")
    print(f"  {q['tets']} tetrahedra, {q['nodes']} nodes, edges {q['edge_mm_mean']:.2f} mm (5-95 %: "
          f"{q['edge_mm_p5']:.2f}-{q['edge_mm_p95']:.2f}); min dihedral {q['min_dihedral_deg']:.1f} deg (1st "
          f"percentile of each tet's smallest {q['dihedral_deg_p1']:.1f}, median {q['dihedral_deg_p50']:.1f}), "
          f"radius ratio min {q['radius_ratio_min']:.3f}, {q['inverted']} inverted")
    print(f"  volume {q['volume_ml']:.3f} ml, the surface's {rep['surface_volume_ml']:.3f} ml "
          f"({rep['volume_error_pct']:+.4f} %)")
    if cycle:
        c = rep["cycle"]
        print(f"  {len(c['frames'])} frames with one connectivity (reference: ED frame {c['reference_frame']}); "
              f"smallest tetrahedron {c['smallest_tet_volume_mm3']:.4f} mm^3, {c['inverted']} inverted, min "
              f"dihedral {c['min_dihedral_deg']:.1f} deg over the cycle")
    for note in rep["notes"]:
        if "septum is unknown" in note:
            print(f"meshrecon volume: warning: {note}", file=sys.stderr)
    sec = rep["seconds"]
    print("  time " + ", ".join(f"{k} {v:.1f} s" for k, v in sec.items()) + f"; total {time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_report(args) -> int:
    from .report import page_kind, write_page

    folder = os.fspath(args.folder)
    if not os.path.isdir(folder):
        raise ValueError(f"{folder}: no such folder (expected a fit, cycle or batch output folder)")
    kind = page_kind(folder)
    path = write_page(folder)
    print(f"wrote {path} ({kind} report; open it in any browser, it needs no network)")
    return 0


def _cmd_batch_scan(args) -> int:
    from .batch import scan_folder, write_manifest

    _check_out(args.out, "file", args.force)
    df, skipped = scan_folder(args.folder, args.layout)
    for why in skipped:
        print(f"meshrecon batch scan: skipped {why}", file=sys.stderr)
    write_manifest(df, args.out, force=args.force)
    print(f"wrote {args.out}: {len(df)} subjects ({args.layout} layout)" + (f", {len(skipped)} folders skipped"
                                                                           if skipped else ""))
    return 0


def _cmd_batch_run(args) -> int:
    from .batch import run_batch

    def started(link):
        if link:
            print(f"meshrecon batch: Dask dashboard at {link}", flush=True)

    def note(line):
        print(f"meshrecon batch: {line}", file=sys.stderr, flush=True)

    res = run_batch(args.manifest, args.out, scheduler=args.scheduler, workers=args.workers, mode=args.mode,
                    force=args.force, retries=args.retries, progress=not args.quiet, on_start=started, on_note=note)
    t = res.summary
    bad = t[t["status"] != "ok"]
    for _, r in bad.iterrows():
        print(f"meshrecon batch: {r['subject']} failed: {r['reason']}", file=sys.stderr)
    print(f"{len(t) - len(bad)} of {len(t)} subjects ok ({res.computed} computed, {res.reused} already done); "
          f"wrote {', '.join(os.path.relpath(p) for p in res.outputs.values())}")
    return 0 if res.all_ok else 1


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .batch.scan import LAYOUTS
    from .cycle.fit import JOINT_SMOOTHNESS
    from .evaluation.comparison import CASES, METHODS as BENCH_METHODS
    from .fitting.optimize import METHODS as OPTIMIZERS
    from .fitting.base_plane import BASE_MODES
    from .fitting.options import MODELS, OCCUPANCIES, PRESETS, SHIFT_MODES
    from .fitting.plausibility import SPACING_RANGE_MM
    from .lv.template import MAX_FACES, MIN_FACES
    from .viz.offscreen import BACKENDS

    p = argparse.ArgumentParser(
        prog="meshrecon",
        description="Smooth, watertight template meshes of anatomy from segmentation labels (units: mm, world frame).",
    )
    p.add_argument("--version", action="version", version=f"meshrecon {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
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

    f = sub.add_parser("fit", help="fit the template to label volumes (NIfTI) and write mesh, report, overlay")
    f.add_argument("inputs", nargs="+", metavar="INPUT", help="label files (.nii/.nii.gz) in one world frame")
    f.add_argument("--myo", type=int, help="myocardium label value")
    f.add_argument("--cavity", type=int, help="LV cavity label value (orientation and volumes)")
    f.add_argument("--rv", type=int, help="right-ventricle label value (septal orientation)")
    f.add_argument("--preset", choices=sorted(PRESETS), help="label values of a public dataset")
    f.add_argument("--rv-myo", type=int, metavar="V",
                   help="--template biv: the RV myocardium's label value, when the labels show the RV free wall (its "
                        "thickness is then fitted within --rv-wall)")
    f.add_argument("--rv-wall", nargs=2, type=float, default=[3.0, 4.0], metavar=("LO", "HI"),
                   help="--template biv: the plausible band of the RV free wall's thickness in mm, a constraint of its fit "
                        "(MMA) with --rv-myo, its centre the thickness without (default 3 4)")
    f.add_argument("--template", default="lv",
                   help="'lv' (canonical, default), 'biv' (the LV and the RV cavity: needs the RV label, --rv or a "
                        "--preset; writes mesh.ply, lv_endo.ply, rv_endo.ply, epi.ply) or a mesh file (.ply .obj .off .stl)")
    f.add_argument("--faces", type=int, default=None,
                   help="face count of the canonical template (default: 2000, 4000 with --occupancy vertex)")
    f.add_argument("--modes", type=int, default=None,
                   help="GHD modes in the last stages (default: from the inputs, 49 for planes, 81 for a dense volume)")
    f.add_argument("--points", type=int, default=None, metavar="N",
                   help="sample points kept from the labels (default: from the inputs, 16000 up to 48000 with the "
                        "labelled voxels; the stages use fewer)")
    f.add_argument("--model", choices=MODELS, default="ghd", help="deformation model (coord: vertex-wise baseline)")
    f.add_argument("--optimizer", choices=OPTIMIZERS, default="lbfgs",
                   help="nlopt L-BFGS (default), nlopt MMA with a real minimum-thickness constraint, scipy L-BFGS-B")
    f.add_argument("--occupancy", choices=OCCUPANCIES, default="sdf",
                   help="occupancy model of the data term (default sdf; vertex/face: the paper's quadratures)")
    f.add_argument("--seed", type=int, default=0, help="seed of the point subsampling (default 0)")
    f.add_argument("--allow-border", action="store_true", help="fit even if the myocardium touches the image border")
    f.add_argument("--spacing-range", nargs=2, type=float, default=list(SPACING_RANGE_MM), metavar=("LO", "HI"),
                   help=f"plausible voxel sizes in mm (default {SPACING_RANGE_MM[0]:g} {SPACING_RANGE_MM[1]:g})")
    f.add_argument("--shifts", choices=SHIFT_MODES, default="auto",
                   help="per-slice breath-hold shift correction (auto: on for slice stacks with 3 or more slices)")
    f.add_argument("--shift-sigma", type=float, default=None, metavar="MM",
                   help="standard deviation of the Gaussian prior on each slice shift (default: from the data, "
                        "twice the RMS of the pre-step's shifts, 0.1-5 mm)")
    f.add_argument("--shift-lax", action="store_true", help="let long-axis slices shift too (default: the reference)")
    f.add_argument("--base", choices=BASE_MODES, default="fit",
                   help="the basal rim: fit (default; tilted and lifted to the base plane that long-axis images or "
                        "dense volumes show, held at its start otherwise) or none (perpendicular to the long axis)")
    f.add_argument("--write-corrected", action="store_true",
                   help="also write the inputs moved by their estimated shifts (corrected/*.nii.gz)")
    f.add_argument("--skip-checks", action="store_true",
                   help="skip the plausibility checks (voxel size, heart size, label geometry)")
    f.add_argument("--quiet", action="store_true", help="no progress bars")
    f.add_argument("--force", action="store_true", help="replace an existing output folder")
    f.add_argument("--render", action="store_true", help="also write render.png (Open3D off-screen; matplotlib if unavailable)")
    f.add_argument("--out", required=True, help="output folder")
    f.set_defaults(func=_cmd_fit)

    cy = sub.add_parser("cycle", help="fit every frame of cine (4-D) label files: meshes, volume and strain curves")
    cy.add_argument("inputs", nargs="+", metavar="INPUT",
                    help="4-D label files (x, y, z, t), one per view (short axis, long axis), same frame count; "
                         "or 3-D files of one view in time order")
    cy.add_argument("--myo", type=int, help="myocardium label value")
    cy.add_argument("--cavity", type=int, help="LV cavity label value")
    cy.add_argument("--rv", type=int, help="right-ventricle label value")
    cy.add_argument("--preset", choices=sorted(PRESETS), help="label values of a public dataset")
    cy.add_argument("--frames", metavar="SPEC", help="frames to fit: start:stop:step (e.g. 0:50:2) or a,b,c (default all)")
    cy.add_argument("--ed", type=int, help="end-diastole frame (default: frame 0 if its fitted cavity is within 2 %% "
                                           "of the largest, else the largest)")
    cy.add_argument("--es", type=int, help="end-systole frame (default: the smallest fitted cavity)")
    cy.add_argument("--faces", type=int, default=None,
                    help="face count of the canonical template (default: 2000, 4000 with --occupancy vertex)")
    cy.add_argument("--template", choices=("lv", "biv"), default="lv",
                    help="lv: the LV myocardium (default); biv: also the RV cavity in every frame (needs the RV label: "
                         "--rv or a --preset): RV volume curve, RVEDV, RVESV, RVEF, RV free-wall GLS")
    cy.add_argument("--rv-myo", type=int, metavar="V",
                    help="--template biv: the RV myocardium's label value (the free wall's thickness is fitted, every frame)")
    cy.add_argument("--modes", type=int, default=None,
                    help="GHD modes (default: from the inputs, 49 for planes, 81 for a dense volume)")
    cy.add_argument("--seed", type=int, default=0, help="seed of the point subsampling (default 0)")
    cy.add_argument("--shifts", choices=SHIFT_MODES, default="auto", help="per-slice shift correction, every frame")
    cy.add_argument("--skip-checks", action="store_true", help="skip the plausibility checks")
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

    d = sub.add_parser("demo", help="fit the shipped end-diastole sample end to end")
    d.add_argument("--out", help="output folder (default: a new ./meshrecon-demo*)")
    d.add_argument("--quiet", action="store_true", help="no progress bars")
    d.add_argument("--force", action="store_true", help="replace an existing output folder")
    d.add_argument("--no-render", action="store_true", help="skip render.png (the Open3D off-screen picture)")
    d.set_defaults(func=_cmd_demo)

    r = sub.add_parser("render", help="render a mesh to PNG off-screen (Open3D; matplotlib if unavailable)")
    r.add_argument("mesh", help="mesh file (.ply .obj .off .stl)")
    r.add_argument("--out", required=True, help="PNG file")
    r.add_argument("--field", help="colour by this PLY vertex property (e.g. region)")
    r.add_argument("--cmap", default=None, help="matplotlib colour map of --field (default: tab10, one colour per "
                                                "value, for a field of labels 0-9 such as region; coolwarm otherwise)")
    r.add_argument("--views", nargs="+", type=_view, default=[(15.0, -60.0), (15.0, 30.0)], metavar="ELEV,AZIM",
                   help="camera elevation,azimuth in degrees about world +z (default: 15,-60 15,30)")
    r.add_argument("--size", nargs=2, type=int, default=[480, 400], metavar=("W", "H"), help="pixels per view")
    r.add_argument("--backend", choices=BACKENDS, default="auto",
                   help="auto: Open3D, falling back to matplotlib with a message (default)")
    r.set_defaults(func=_cmd_render)

    e = sub.add_parser("evaluate", help="Dice, Chamfer, Hausdorff and quality of a mesh against a label volume")
    e.add_argument("mesh", help="mesh file (world mm)")
    e.add_argument("--truth", required=True, help="label volume (.nii/.nii.gz) to compare with")
    e.add_argument("--label", required=True, type=int, help="label value of the structure")
    e.add_argument("--slices", nargs="*", help="label files whose planes get a 2-D Dice each")
    e.add_argument("--points", type=int, default=20000, help="points sampled per surface for distances")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--json", help="also write the JSON to this file")
    e.set_defaults(func=_cmd_evaluate)

    b = sub.add_parser("baseline", help="baseline reconstructions: marching cubes (mc) or vertex-wise DVS (coord)")
    b.add_argument("method", choices=["mc", "coord"])
    b.add_argument("inputs", nargs="+", metavar="INPUT")
    b.add_argument("--myo", type=int, help="myocardium label value")
    b.add_argument("--cavity", type=int)
    b.add_argument("--rv", type=int)
    b.add_argument("--preset", choices=sorted(PRESETS))
    b.add_argument("--smooth", action="store_true", help="mc: Taubin smoothing (Open3D)")
    b.add_argument("--iterations", type=int, default=30, help="mc: Taubin iterations (default 30)")
    b.add_argument("--quiet", action="store_true")
    b.add_argument("--force", action="store_true")
    b.add_argument("--out", required=True, help="mc: mesh file; coord: output folder")
    b.set_defaults(func=_cmd_baseline)

    c = sub.add_parser("clinical", help="EDV, ESV, EF, mass and global strains from an ED and an ES fit (of "
                                        "biventricular fits also RVEDV, RVESV, RVSV, RVEF and RV free-wall GLS)")
    c.add_argument("--ed", required=True, help="output folder of the end-diastole fit")
    c.add_argument("--es", required=True, help="output folder of the end-systole fit")
    c.add_argument("--csv", help="also write one CSV row here")
    c.add_argument("--force", action="store_true")
    c.set_defaults(func=_cmd_clinical)

    v = sub.add_parser("volume", help="simulation-ready tetrahedra of a fit or a cycle: tagged boundaries, "
                                      "ventricular coordinates, LDRB fibres, AHA segments (VTU, XDMF, openCARP)")
    v.add_argument("source", help="a fit folder (mesh.ply + params.npz), a cycle folder (cycle.npz: one mesh per "
                                  "frame, one connectivity) or a mesh file with a 'region' property")
    v.add_argument("--out", required=True, help="output folder")
    v.add_argument("--edge", type=float, default=1.5, help="target tetrahedron edge length in mm (default 1.5)")
    v.add_argument("--fibres", choices=["ldrb", "none"], default="ldrb",
                   help="rule-based fibres (Bayer et al. 2012; default) or none")
    v.add_argument("--alpha-endo", type=float, default=60.0, help="helix angle at the endocardium, degrees (60)")
    v.add_argument("--alpha-epi", type=float, default=-60.0, help="helix angle at the epicardium, degrees (-60)")
    v.add_argument("--beta-endo", type=float, default=0.0, help="sheet angle at the endocardium, degrees (0)")
    v.add_argument("--beta-epi", type=float, default=0.0, help="sheet angle at the epicardium, degrees (0)")
    v.add_argument("--format", nargs="+", choices=["vtu", "xdmf", "carp", "all"], default=["vtu"],
                   help="files to write (default vtu; all: vtu xdmf carp)")
    v.add_argument("--exclude-frames", nargs="+", type=int, default=[], metavar="FRAME",
                   help="with a cycle folder: leave these frames out (e.g. ones whose fitted surface intersects itself)")
    v.add_argument("--force", action="store_true", help="replace an existing --out")
    v.set_defaults(func=_cmd_volume)

    rp = sub.add_parser("report", help="(re)build the HTML QC page of a fit, cycle or batch folder")
    rp.add_argument("folder", help="a meshrecon fit, cycle or batch output folder")
    rp.set_defaults(func=_cmd_report)

    bp = sub.add_parser("batch", help="cohorts: scan a folder into a manifest, run a manifest on Dask")
    bsub = bp.add_subparsers(dest="batch_command", metavar="ACTION", required=True)
    bs = bsub.add_parser("scan", help="write a manifest (CSV) from an ACDC or UK Biobank folder layout")
    bs.add_argument("folder", help="folder holding one sub-folder per subject")
    bs.add_argument("--layout", choices=LAYOUTS, required=True)
    bs.add_argument("--out", required=True, help="manifest CSV to write")
    bs.add_argument("--force", action="store_true", help="overwrite an existing manifest")
    bs.set_defaults(func=_cmd_batch_scan)
    br = bsub.add_parser("run", help="fit every subject of a manifest on a Dask cluster (resumable)")
    br.add_argument("manifest", help="manifest CSV (see meshrecon batch scan)")
    br.add_argument("--out", required=True, help="output folder (one sub-folder per subject, summary.csv/png)")
    br.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster (default 2)")
    br.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://host:8786) instead")
    br.add_argument("--mode", choices=["edes"], default="edes", help="edes: fit the ED and ES phases")
    br.add_argument("--retries", type=int, default=2,
                    help="how many times a subject whose worker process died (killed, out of memory) is given to "
                         "another worker (default 2; a local cluster's allowed-failures). A fit that fails by itself "
                         "is not retried")
    br.add_argument("--force", action="store_true", help="recompute subjects already done")
    br.add_argument("--quiet", action="store_true", help="no progress bar")
    br.set_defaults(func=_cmd_batch_run)

    m = sub.add_parser("benchmark", help="the comparison table on the phantoms (Markdown and CSV)")
    m.add_argument("--out", default="benchmark", help="folder for comparison.md and comparison.csv (default ./benchmark)")
    m.add_argument("--cases", nargs="+", default=list(CASES), choices=CASES)
    m.add_argument("--methods", nargs="+", default=list(BENCH_METHODS), choices=BENCH_METHODS,
                   help="rows to run (default: all; the paper's quadratures are 'GHD+DVS (vertex)' and "
                        "'GHD+DVS (face)')")
    m.add_argument("--quiet", action="store_true")
    m.add_argument("--real", metavar="DIR", default=None,
                   help="instead, the real-anatomy benchmark of DIR/cases.json (as benchmarks/bench_real.py): one JSON "
                        "line per fit, ablation, ED/ES pair and shifted stack")
    m.add_argument("--real-cases", nargs="+", default=None, metavar="NAME", help="with --real: these cases only")
    m.add_argument("--no-ablations", action="store_true", help="with --real: the defaults and --shifts none only")
    m.add_argument("--shift-rms", nargs="*", type=float, default=[1.0, 2.0, 4.0], metavar="MM",
                   help="with --real: RMS of the synthetic breath-hold shifts (none given: no shifted stacks)")
    m.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="with --real: seeds of the shifts")
    m.set_defaults(func=_cmd_benchmark)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    _RECEIVED.clear()
    try:
        try:
            return int(args.func(args) or 0)
        except Exception as exc:
            # a signal's KeyboardInterrupt that a compiled extension turned into another error
            # (pybind11 makes it "ImportError: initialization failed" during an import)
            if _RECEIVED:
                raise Interrupted(_RECEIVED[0]) from exc
            raise
    except (ValueError, TypeError, OSError, RuntimeError, FloatingPointError) as exc:
        print(f"meshrecon {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except MemoryError as exc:
        print(f"meshrecon {args.command}: error: out of memory ({_one_line(exc) or 'allocation failed'}); "
              "is an input much larger than it should be?", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        written = getattr(exc, "written", None) or "nothing was written"
        print(f"meshrecon {args.command}: interrupted ({signal.Signals(signum).name}); {written}", file=sys.stderr)
        if _RECEIVED:
            # a real signal: everything is cleaned up; leave now, before the interpreter's shutdown
            # runs the exit handlers of half-initialised extensions (Open3D's sets exit code 1)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(128 + int(signum))
        return 128 + int(signum)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _one_line(exc) -> str:
    """An exception as one line; OS errors as ``path: reason`` rather than ``[Errno 13] ...``."""
    text = str(exc)
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}" if exc.filename is not None else exc.strerror
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
