"""Run a cohort on Dask: one task per subject, resumable, fault-tolerant, one table out.

:func:`run_batch` submits every subject that is not already complete (see
:mod:`meshrecon.batch.subject`) to a ``dask.distributed`` cluster: by default a
``LocalCluster`` of ``workers`` single-threaded processes it starts itself, or an existing
cluster given by its scheduler address (``dask scheduler`` on one machine, ``dask worker
tcp://HOST:8786`` on each node). A task lost with its worker (a killed process, a node
gone) is given to another worker up to ``retries`` times; a subject that fails becomes a
``status="failed"`` row with its reason, and the batch goes on. The output folder is locked
while a batch writes to it. At the end ``DIR/summary.csv`` (and ``summary.parquet``
when pyarrow is installed) and ``DIR/summary.png`` are written atomically.
"""

from __future__ import annotations

import os
import shutil
import time

import numpy as np

from .manifest import read_manifest
from .subject import DONE, SUMMARY_COLUMNS, completed_row, process_subject, temporaries
from .cluster import batch_client, local_workers, probe_scheduler

__all__ = ["run_batch", "summary_figure", "BatchResult", "local_workers", "probe_scheduler"]


class BatchResult:
    """What a batch did: the summary table and how many subjects were computed or reused."""

    def __init__(self, summary, computed: int, reused: int, dashboard: str | None, outputs: dict):
        self.summary, self.computed, self.reused, self.dashboard, self.outputs = summary, computed, reused, dashboard, outputs

    @property
    def all_ok(self) -> bool:
        return bool((self.summary["status"] == "ok").all())


LOCK = ".meshrecon-batch.lock"


class _OutputLock:
    """An exclusive lock on a batch's output folder (``fcntl.flock`` of a hidden file in it).

    The kernel releases it when the process dies, so a killed run never blocks the next; the
    file is removed on release.
    """

    def __init__(self, out_dir: str):
        import fcntl

        self.path = os.path.join(out_dir, LOCK)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                try:
                    holder = os.read(fd, 200).decode("utf-8", "replace").strip() or "another process"
                finally:
                    os.close(fd)
                raise FileExistsError(f"--out {out_dir}: another batch run ({holder}) is writing there; wait for it "
                                      "to finish or give another --out") from None
            # the holder before us may have removed the file after we opened it: lock the one on disk
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        import socket

        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}".encode())
        self.fd = fd

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.remove(self.path)
        except FileNotFoundError:
            pass
        os.close(self.fd)
        self.fd = None


def _remove_temporaries(out_dir: str, subjects) -> None:
    """The hidden temporary folders of these subjects' tasks (begun by a task that was killed)."""
    for p in temporaries(out_dir, subjects):
        shutil.rmtree(p, ignore_errors=True)


def _kept(out_dir: str, subjects) -> int:
    return sum(os.path.isfile(os.path.join(out_dir, str(s), DONE)) for s in subjects)


def _lost_reason(exc, retries: int, external: bool) -> str:
    from distributed import KilledWorker

    if isinstance(exc, KilledWorker):
        times = "once" if retries == 0 else f"{retries + 1} times"
        return (f"its worker process died {times} while fitting it (--retries {retries}"
                + (", the external scheduler's allowed-failures" if external else "") + ")")
    return f"{type(exc).__name__}: {exc}"


def run_batch(manifest, out_dir, client=None, scheduler: str | None = None, workers: int = 2, mode: str = "edes",
              force: bool = False, retries: int = 2, progress: bool = True, on_start=None, on_note=None) -> BatchResult:
    """Fit every subject of ``manifest`` on a Dask cluster; write ``out_dir/<subject>/`` and the summary.

    Parameters
    ----------
    manifest : str or pandas.DataFrame
        See :mod:`meshrecon.batch.manifest`.
    out_dir : str
        Created if missing; its subjects already complete (``done.json`` matching the row,
        every listed output present and unchanged) are kept unless ``force``. Locked while
        the batch runs: a second batch into the same folder is refused.
    client : distributed.Client, optional
        Use this client (and its cluster) as it is.
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``) when no ``client`` is given;
        checked to answer as one within :data:`~meshrecon.batch.cluster.SCHEDULER_TIMEOUT_S`.
    workers : int
        Worker processes of the LocalCluster started otherwise (one thread each), capped at
        the cores and memory (:func:`local_workers`).
    retries : int
        How many times a subject whose worker process died (killed, out of memory, a node
        lost) is given to another worker (the LocalCluster's ``allowed-failures``). A fit that
        fails by itself is not retried: it is a ``failed`` row with its reason.
    on_start : callable, optional
        Called with the dashboard link once the cluster is up.
    on_note : callable, optional
        Called with each one-line note (workers capped, subjects recomputed); default: none.

    Returns
    -------
    BatchResult
    """
    import pandas as pd
    from distributed import as_completed

    from ..io.atomic import check_output

    note = on_note or (lambda line: None)
    if mode not in ("edes",):
        raise ValueError(f"mode: expected 'edes' (the cardiac-cycle mode needs 4-D fits), got {mode!r}")
    if isinstance(retries, bool) or not isinstance(retries, (int, np.integer)) or retries < 0:
        raise ValueError(f"--retries: expected a number of retries >= 0, got {retries!r}")
    if client is None and not scheduler:
        workers, capped = local_workers(workers)
        if capped:
            note(capped)
    df = read_manifest(manifest)
    out_dir = os.path.abspath(os.fspath(out_dir))
    created = False
    if os.path.lexists(out_dir) and not os.path.isdir(out_dir):
        raise NotADirectoryError(f"--out {out_dir}: is a file; expected a folder for the subjects and the summary"
                                 + (" (--force recomputes subjects, it does not replace files)" if force else ""))
    if not os.path.isdir(out_dir):
        check_output(out_dir, kind="folder", force=False, name="--out")
        os.mkdir(out_dir)
        created = True
    try:
        lock = _OutputLock(out_dir)
    except BaseException:
        if created:
            os.rmdir(out_dir)
        raise
    rows = {r["subject"]: r for r in df.to_dict("records")}
    client = cluster = None
    own = False
    bar = None
    try:
        why = []
        done = {} if force else {s: completed_row(out_dir, r, why) for s, r in rows.items()}
        for line in why:
            note(line)
        done = {s: v for s, v in done.items() if v is not None}
        todo = [s for s in rows if s not in done]
        results = dict(done)
        if todo:
            client, cluster, own = batch_client(client, scheduler, workers, retries)
        dashboard = getattr(client, "dashboard_link", None) if client is not None else None
        if on_start is not None:
            on_start(dashboard)
        if todo:
            from ..report import ensure_plotly

            ensure_plotly(out_dir)  # the subjects' pages and the index load it from here
            _index(out_dir, rows, results)
            futures = {client.submit(process_subject, rows[s], out_dir, mode, key=f"meshrecon-{s}-{time.time_ns()}",
                                     retries=0, pure=False): s for s in todo}
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(rows), initial=len(done), desc="subjects", unit="subject", dynamic_ncols=True)
            failed, last_index = 0, time.monotonic()
            for fut in as_completed(futures):
                s = futures[fut]
                try:
                    results[s] = fut.result()
                except Exception as exc:  # a task that kept losing its worker, or a scheduler error
                    results[s] = {"subject": s, "status": "failed",
                                  "reason": _lost_reason(exc, retries, external=cluster is None)}
                failed += results[s].get("status") != "ok"
                if time.monotonic() - last_index > INDEX_EVERY_S:  # a running batch can be watched
                    _index(out_dir, rows, results)
                    last_index = time.monotonic()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(done=len(results), failed=failed, running=len(rows) - len(results), refresh=False)
        _close(client, cluster, own)
        client = cluster = None
        _remove_temporaries(out_dir, rows)
        table = pd.DataFrame([results[s] for s in rows])
        cols = list(SUMMARY_COLUMNS) + [c for c in table.columns if c not in SUMMARY_COLUMNS]
        table = table.reindex(columns=cols)
        outputs = _write_summary(table, out_dir)
    except BaseException as exc:
        _close(client, cluster, own)
        _remove_temporaries(out_dir, rows)  # what the killed tasks had begun
        lock.release()
        kept = _kept(out_dir, rows)
        if created and not os.listdir(out_dir):
            os.rmdir(out_dir)  # failed before any work: leave no empty --out behind
        elif isinstance(exc, KeyboardInterrupt):
            exc.written = (f"{kept} complete subject(s) kept in {out_dir}, nothing half-written; run again to resume"
                           if kept else "nothing was written")
        raise
    finally:
        if bar is not None:
            bar.close()
    lock.release()
    return BatchResult(table, computed=len(todo), reused=len(done), dashboard=dashboard, outputs=outputs)


def _close(client, cluster, own) -> None:
    if client is not None and own:
        client.close()
    if cluster is not None:
        cluster.close()


#: Seconds between two rewrites of ``index.html`` while a batch runs (and once at the end).
INDEX_EVERY_S = 10.0


def _index(out_dir: str, rows, results) -> None:
    """``index.html`` of the subjects finished so far, the others listed as running. A page that
    cannot be written is a warning, not the end of the cohort's run (the final one is not optional)."""
    import warnings

    import pandas as pd

    from ..report import write_batch_index

    table = pd.DataFrame([results.get(s) or {"subject": s, "status": "running", "reason": "not finished yet"}
                          for s in rows])
    try:
        write_batch_index(out_dir, table)
    except Exception as exc:  # noqa: BLE001 - reported, and the batch goes on
        warnings.warn(f"index.html could not be updated while the batch runs: {type(exc).__name__}: {exc}",
                      RuntimeWarning, stacklevel=2)


def _write_summary(table, out_dir: str) -> dict:
    from ..io.atomic import atomic_path
    from ..report import write_batch_index

    paths = {"csv": os.path.join(out_dir, "summary.csv"), "png": os.path.join(out_dir, "summary.png")}
    with atomic_path(paths["csv"]) as tmp:
        table.to_csv(tmp, index=False)
    import importlib.util

    if importlib.util.find_spec("pyarrow") is not None:  # Parquet only where pyarrow is installed
        paths["parquet"] = os.path.join(out_dir, "summary.parquet")
        with atomic_path(paths["parquet"]) as tmp:
            table.to_parquet(tmp, index=False)
    summary_figure(table, paths["png"])
    paths["index"] = write_batch_index(out_dir, table)
    return paths


def summary_figure(table, path: str) -> str:
    """Distributions of EF, EDV and mass, and a QC scatter (Dice on the samples vs seconds), as PNG."""
    from ..viz.plots import pyplot, save_png

    plt = pyplot()
    ok = table[table["status"] == "ok"]
    fig, ax = plt.subplots(1, 4, figsize=(13, 3))
    for a, (col, label) in zip(ax[:3], (("ef_pct", "EF (%)"), ("edv_ml", "EDV (ml)"), ("lv_mass_g", "LV mass (g)"))):
        vals = ok[col].astype(float).dropna()
        a.hist(vals, bins=max(5, min(30, len(vals))), color="#2980b9")
        a.set_xlabel(label)
        a.set_ylabel("subjects")
    q = ok.dropna(subset=["dice_ed", "seconds"])
    ax[3].scatter(q["seconds"].astype(float), q["dice_ed"].astype(float), s=12, label="ED")
    ax[3].scatter(q["seconds"].astype(float), q["dice_es"].astype(float), s=12, label="ES")
    ax[3].set_xlabel("seconds per subject")
    ax[3].set_ylabel("Dice on the labelled points")
    ax[3].legend(fontsize=7)
    n_bad = int((table["status"] != "ok").sum())
    fig.suptitle(f"{len(ok)} subjects ok, {n_bad} failed", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, 80)
