"""The batch's cluster: local workers capped by the machine, a scheduler address checked before any work."""

import os
import socket
import threading
import time

import pandas as pd
import pytest

from meshrecon.batch import run_batch
from meshrecon.batch import cluster as batch_cluster
from meshrecon.cli import main

from _cli import entries, one_line_error


@pytest.mark.parametrize("workers", ["0", "-1"])
def test_workers_that_cannot_work_are_refused_and_leave_no_output(tmp_path, capsys, workers):
    """--workers 0 and -1 hung (killed at 90 s)."""
    pd.DataFrame({"subject": ["a"], "ed_sax": ["a.nii.gz"], "preset": ["ukbb"]}).to_csv(tmp_path / "m.csv", index=False)
    assert main(["batch", "run", str(tmp_path / "m.csv"), "--out", str(tmp_path / "o"), "--workers", workers]) == 2
    assert f"--workers: expected a positive number of worker processes, got {workers}" in \
        one_line_error(capsys.readouterr().err, "batch")
    assert entries(tmp_path) == ["m.csv"]


def test_more_workers_than_the_machine_has_are_capped():
    """--workers 1000 on 2 cores started 115 processes and 5 GB in 55 s, and climbed."""
    n, note = batch_cluster.local_workers(1000)
    cores = len(os.sched_getaffinity(0))
    assert 1 <= n <= cores and note.startswith(f"--workers 1000: capped at {n}")
    assert batch_cluster.local_workers(1) == (1, None)
    with pytest.raises(ValueError, match="--retries: expected a number of retries >= 0, got -1"):
        run_batch(pd.DataFrame({"subject": ["a"], "ed_sax": ["a.nii.gz"], "preset": ["ukbb"]}), "/nonexistent/o",
                  retries=-1)


class _Server:
    """A TCP port that is not a Dask scheduler: silent (as an HTTP server waiting for a request) or chatty."""

    def __init__(self, greeting: bytes = b""):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.greeting, self.conns = greeting, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.greeting:
                c.sendall(self.greeting)

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


def test_a_scheduler_address_that_is_no_scheduler_is_said_within_the_timeout(tmp_path, capsys, monkeypatch):
    """An HTTP port hung past 120 s despite the 30 s timeout; another address gave 'out of memory (3.07 EiB)';
    a run that failed before any work left an empty --out."""
    monkeypatch.setattr(batch_cluster, "SCHEDULER_TIMEOUT_S", 2.0)
    pd.DataFrame({"subject": ["a"], "ed_sax": ["a.nii.gz"], "preset": ["ukbb"]}).to_csv(tmp_path / "m.csv", index=False)
    silent, chatty = _Server(), _Server(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n" + b"x" * 64)
    try:
        cases = [(f"tcp://127.0.0.1:{silent.port}", "sent no Dask handshake within 2 s"),
                 (f"tcp://127.0.0.1:{chatty.port}", "answers, but not as a Dask scheduler"),
                 ("tcp://127.0.0.1:9", "no Dask scheduler at tcp://127.0.0.1:9"),
                 ("nonsense://x", "--scheduler nonsense://x: expected a Dask scheduler address tcp://HOST:PORT")]
        for address, msg in cases:
            t0 = time.monotonic()
            rc = main(["batch", "run", str(tmp_path / "m.csv"), "--out", str(tmp_path / "o"), "--scheduler", address])
            line = one_line_error(capsys.readouterr().err, "batch")
            assert rc == 2 and msg in line and "memory" not in line, line
            assert time.monotonic() - t0 < 10
            assert entries(tmp_path) == ["m.csv"]  # no empty --out left behind
    finally:
        silent.close()
        chatty.close()


def test_a_real_scheduler_passes_the_probe():
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=True, dashboard_address=None) as cluster:
        batch_cluster.probe_scheduler(cluster.scheduler_address, timeout=5)
