"""Run a cohort on Dask: one task per subject, resumable, fault-tolerant, one table out.

:func:`run_batch` submits every subject that is not already complete (see
:mod:`meshrecon.batch.subject`) to a ``dask.distributed`` cluster: by default a
``LocalCluster`` of ``workers`` single-threaded processes it starts itself, or an existing
cluster given by its scheduler address (``dask scheduler`` on one machine, ``dask worker
tcp://HOST:8786`` on each node). A task lost with its worker (a killed process, a node
gone) is retried (``retries``); a subject that fails becomes a ``status="failed"`` row with
its reason, and the batch goes on. At the end ``DIR/summary.csv`` (and ``summary.parquet``
when pyarrow is installed) and ``DIR/summary.png`` are written atomically.
"""

from __future__ import annotations

import os
import shutil
import time

from .manifest import read_manifest
from .subject import SINGLE_THREAD_ENV, SUMMARY_COLUMNS, completed_row, process_subject

__all__ = ["run_batch", "summary_figure", "BatchResult"]


class BatchResult:
    """What a batch did: the summary table and how many subjects were computed or reused."""

    def __init__(self, summary, computed: int, reused: int, dashboard: str | None, outputs: dict):
        self.summary, self.computed, self.reused, self.dashboard, self.outputs = summary, computed, reused, dashboard, outputs

    @property
    def all_ok(self) -> bool:
        return bool((self.summary["status"] == "ok").all())


def _client(client, scheduler, workers):
    """``(client, cluster or None)``: the given client, one connected to ``scheduler``, or a new LocalCluster."""
    from distributed import Client, LocalCluster

    if client is not None:
        return client, None, False
    if scheduler:
        return Client(scheduler, timeout="30s"), None, True
    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, dashboard_address=":0",
                           env=dict(SINGLE_THREAD_ENV), silence_logs=40)
    return Client(cluster), cluster, True


def _remove_temporaries(out_dir: str, subjects) -> None:
    """The hidden temporary folders of these subjects' tasks (begun by a task that was killed)."""
    prefixes = tuple(f".{s}." for s in subjects)
    for name in os.listdir(out_dir):
        p = os.path.join(out_dir, name)
        if name.startswith(prefixes) and os.path.isdir(p):
            shutil.rmtree(p, ignore_errors=True)


def run_batch(manifest, out_dir, client=None, scheduler: str | None = None, workers: int = 2, mode: str = "edes",
              force: bool = False, retries: int = 2, progress: bool = True, on_start=None) -> BatchResult:
    """Fit every subject of ``manifest`` on a Dask cluster; write ``out_dir/<subject>/`` and the summary.

    Parameters
    ----------
    manifest : str or pandas.DataFrame
        See :mod:`meshrecon.batch.manifest`.
    out_dir : str
        Created if missing; its subjects already complete are kept unless ``force``.
    client : distributed.Client, optional
        Use this client (and its cluster) as it is.
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:8786``) when no ``client`` is given.
    workers : int
        Worker processes of the LocalCluster started otherwise (one thread each).
    on_start : callable, optional
        Called with the dashboard link once the cluster is up.

    Returns
    -------
    BatchResult
    """
    import pandas as pd
    from distributed import as_completed

    from ..io.atomic import check_output

    if mode not in ("edes",):
        raise ValueError(f"mode: expected 'edes' (the cardiac-cycle mode needs 4-D fits), got {mode!r}")
    df = read_manifest(manifest)
    out_dir = os.path.abspath(os.fspath(out_dir))
    if not os.path.isdir(out_dir):
        check_output(out_dir, kind="folder", force=False, name="--out")
        os.mkdir(out_dir)
    rows = {r["subject"]: r for r in df.to_dict("records")}
    done = {} if force else {s: completed_row(out_dir, r) for s, r in rows.items()}
    done = {s: v for s, v in done.items() if v is not None}
    todo = [s for s in rows if s not in done]
    results = dict(done)
    client, cluster, own = _client(client, scheduler, workers) if todo else (None, None, False)
    dashboard = getattr(client, "dashboard_link", None) if client is not None else None
    if on_start is not None:
        on_start(dashboard)
    bar = None
    try:
        if todo:
            futures = {client.submit(process_subject, rows[s], out_dir, mode, key=f"meshrecon-{s}-{time.time_ns()}",
                                     retries=retries, pure=False): s for s in todo}
            if progress:
                from tqdm import tqdm

                bar = tqdm(total=len(rows), initial=len(done), desc="subjects", unit="subject", dynamic_ncols=True)
            failed = 0
            for fut in as_completed(futures):
                s = futures[fut]
                try:
                    results[s] = fut.result()
                except Exception as exc:  # a task that kept losing its worker, or a scheduler error
                    results[s] = {"subject": s, "status": "failed", "reason": f"{type(exc).__name__}: {exc}"}
                failed += results[s].get("status") != "ok"
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(done=len(results), failed=failed, running=len(rows) - len(results), refresh=False)
    except BaseException:
        if client is not None and own:
            client.close()
        if cluster is not None:
            cluster.close()
        _remove_temporaries(out_dir, rows)  # what the killed tasks had begun
        raise
    finally:
        if bar is not None:
            bar.close()
    if client is not None and own:
        client.close()
    if cluster is not None:
        cluster.close()
    _remove_temporaries(out_dir, rows)
    table = pd.DataFrame([results[s] for s in rows])
    cols = list(SUMMARY_COLUMNS) + [c for c in table.columns if c not in SUMMARY_COLUMNS]
    table = table.reindex(columns=cols)
    outputs = _write_summary(table, out_dir)
    return BatchResult(table, computed=len(todo), reused=len(done), dashboard=dashboard, outputs=outputs)


def _write_summary(table, out_dir: str) -> dict:
    from ..io.atomic import atomic_path

    paths = {"csv": os.path.join(out_dir, "summary.csv"), "png": os.path.join(out_dir, "summary.png")}
    with atomic_path(paths["csv"]) as tmp:
        table.to_csv(tmp, index=False)
    import importlib.util

    if importlib.util.find_spec("pyarrow") is not None:  # Parquet only where pyarrow is installed
        paths["parquet"] = os.path.join(out_dir, "summary.parquet")
        with atomic_path(paths["parquet"]) as tmp:
            table.to_parquet(tmp, index=False)
    summary_figure(table, paths["png"])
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
