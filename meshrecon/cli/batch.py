"""The ``batch`` command: a folder scanned into a manifest, a manifest run on Dask."""

from __future__ import annotations

import os
import sys

from .common import check_out


def _cmd_batch_scan(args) -> int:
    from ..batch import scan_folder, write_manifest

    check_out(args.out, "file", args.force)
    df, skipped = scan_folder(args.folder, args.layout)
    for why in skipped:
        print(f"meshrecon batch scan: skipped {why}", file=sys.stderr)
    write_manifest(df, args.out, force=args.force)
    print(f"wrote {args.out}: {len(df)} subjects ({args.layout} layout)" + (f", {len(skipped)} folders skipped"
                                                                           if skipped else ""))
    return 0


def _cmd_batch_run(args) -> int:
    from ..batch import run_batch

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


def register_batch(sub) -> None:
    """The ``batch`` sub-command's arguments."""
    from ..batch.scan import LAYOUTS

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
