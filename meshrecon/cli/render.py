"""The ``render`` command: a mesh drawn off-screen to PNG."""

from __future__ import annotations

import sys

from .common import check_out, view_angles


def _cmd_render(args) -> int:
    from ..io.meshes import read_mesh
    from ..viz.offscreen import field_colour_map, render_png

    check_out(args.out, "file", True)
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


def register_render(sub) -> None:
    """The ``render`` sub-command's arguments."""
    from ..viz.offscreen import BACKENDS

    r = sub.add_parser("render", help="render a mesh to PNG off-screen (Open3D; matplotlib if unavailable)")
    r.add_argument("mesh", help="mesh file (.ply .obj .off .stl)")
    r.add_argument("--out", required=True, help="PNG file")
    r.add_argument("--field", help="colour by this PLY vertex property (e.g. region)")
    r.add_argument("--cmap", default=None, help="matplotlib colour map of --field (default: tab10, one colour per "
                                                "value, for a field of labels 0-9 such as region; coolwarm otherwise)")
    r.add_argument("--views", nargs="+", type=view_angles, default=[(15.0, -60.0), (15.0, 30.0)], metavar="ELEV,AZIM",
                   help="camera elevation,azimuth in degrees about world +z (default: 15,-60 15,30)")
    r.add_argument("--size", nargs=2, type=int, default=[480, 400], metavar=("W", "H"), help="pixels per view")
    r.add_argument("--backend", choices=BACKENDS, default="auto",
                   help="auto: Open3D, falling back to matplotlib with a message (default)")
    r.set_defaults(func=_cmd_render)
