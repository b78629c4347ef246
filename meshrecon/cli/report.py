"""The ``report`` command: the HTML QC page of a fit, cycle or batch folder rebuilt."""

from __future__ import annotations

import os


def _cmd_report(args) -> int:
    from ..report import page_kind, write_page

    folder = os.fspath(args.folder)
    if not os.path.isdir(folder):
        raise ValueError(f"{folder}: no such folder (expected a fit, cycle or batch output folder)")
    kind = page_kind(folder)
    path = write_page(folder)
    print(f"wrote {path} ({kind} report; open it in any browser, it needs no network)")
    return 0


def register_report(sub) -> None:
    """The ``report`` sub-command's arguments."""
    rp = sub.add_parser("report", help="(re)build the HTML QC page of a fit, cycle or batch folder")
    rp.add_argument("folder", help="a meshrecon fit, cycle or batch output folder")
    rp.set_defaults(func=_cmd_report)
