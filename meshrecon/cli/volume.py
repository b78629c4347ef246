"""The ``volume`` command: simulation-ready tetrahedra of a fit or a cycle."""

from __future__ import annotations

import os
import sys

from .common import check_out


def _cmd_volume(args) -> int:
    import time

    from ..volume.build import is_cycle_folder, volume_from_fit, volume_of_cycle, write_volume_outputs

    t0 = time.perf_counter()
    out = check_out(args.out, "folder", args.force)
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


def register_volume(sub) -> None:
    """The ``volume`` sub-command's arguments."""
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
