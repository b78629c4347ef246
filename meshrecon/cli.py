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
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, TypeError, FileNotFoundError, FileExistsError) as exc:
        print(f"meshrecon {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"meshrecon {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
