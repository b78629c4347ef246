"""The Dask cluster of a batch: how many local workers the machine can hold, a scheduler checked before
any work is submitted, and the client (a ``LocalCluster`` started here, or an existing scheduler).
"""

from __future__ import annotations

import os

import numpy as np

from .subject import SINGLE_THREAD_ENV

__all__ = ["WORKER_MEMORY_BYTES", "SCHEDULER_TIMEOUT_S", "local_workers", "probe_scheduler"]


#: Memory a worker may need for one subject (a 4 000-face fit of a dense volume peaks near it).
WORKER_MEMORY_BYTES = 1 << 30


#: How long a scheduler address is given to answer before the batch gives up.
SCHEDULER_TIMEOUT_S = 30.0


def local_workers(requested) -> tuple[int, str | None]:
    """``(workers, note)``: the worker processes of a local cluster, capped at the machine.

    More workers than cores only slow every fit down, and each needs about
    :data:`WORKER_MEMORY_BYTES`; the request is capped at the usable cores and at the
    available memory, with a note saying so.
    """
    import psutil

    if isinstance(requested, bool) or not isinstance(requested, (int, np.integer)) or requested < 1:
        raise ValueError(f"--workers: expected a positive number of worker processes, got {requested!r}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    by_memory = max(1, int(psutil.virtual_memory().available // WORKER_MEMORY_BYTES))
    n = min(int(requested), cores, by_memory)
    if n == requested:
        return n, None
    why = (f"the {cores} usable core(s)" if n == cores else
           f"the memory available ({psutil.virtual_memory().available / 2**30:.1f} GB, about 1 GB per worker)")
    return n, f"--workers {requested}: capped at {n}, {why}"


def probe_scheduler(address: str, timeout: float = SCHEDULER_TIMEOUT_S) -> None:
    """Raise ``ConnectionError("no Dask scheduler at ADDRESS ...")`` unless ``address`` answers as one.

    A Dask scheduler speaks first: on a new TCP connection it sends its handshake, a message
    framed by two little-endian 64-bit counts (bytes, then frames). A port that answers
    nothing (an HTTP server waits for a request), answers something else, refuses or is
    unreachable is reported within ``timeout`` seconds, instead of the hang or the
    misread frame length ("Unable to allocate 3 EiB") that ``distributed`` gives.
    """
    import socket
    import struct
    from urllib.parse import urlsplit

    text = str(address).strip()
    parts = urlsplit(text if "://" in text else f"tcp://{text}")
    if parts.scheme not in ("tcp", "tls"):
        raise ValueError(f"--scheduler {address}: expected a Dask scheduler address tcp://HOST:PORT (or tls://), "
                         f"got the scheme {parts.scheme!r}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or not port:
        raise ValueError(f"--scheduler {address}: expected a Dask scheduler address tcp://HOST:PORT")
    if parts.scheme == "tls":
        return  # the handshake is behind TLS: leave it to distributed (with its timeout)
    where = f"no Dask scheduler at {text}"
    try:
        conn = socket.create_connection((host, port), timeout=timeout)
    except socket.timeout:
        raise ConnectionError(f"{where}: no answer within {timeout:g} s") from None
    except OSError as exc:
        raise ConnectionError(f"{where}: {exc.strerror or exc}") from None
    try:
        conn.settimeout(timeout)
        head = b""
        while len(head) < 16:
            chunk = conn.recv(16 - len(head))
            if not chunk:
                break
            head += chunk
    except socket.timeout:
        raise ConnectionError(f"{where}: the port accepts connections but sent no Dask handshake within "
                              f"{timeout:g} s (another service listens there)") from None
    except OSError as exc:
        raise ConnectionError(f"{where}: {exc.strerror or exc}") from None
    finally:
        conn.close()
    if len(head) < 16:
        raise ConnectionError(f"{where}: the port closed the connection without a Dask handshake")
    nbytes, nframes = struct.unpack("<QQ", head)
    if not (0 < nframes <= 64 and 0 < nbytes < (1 << 24)):
        raise ConnectionError(f"{where}: the port answers, but not as a Dask scheduler (another service listens "
                              "there)")


def batch_client(client, scheduler, workers, retries):
    """``(client, cluster or None, own)``: the given client, one connected to ``scheduler``, or a new LocalCluster.

    A LocalCluster's scheduler allows ``retries`` worker deaths per task (Dask's
    ``allowed-failures``); an external scheduler keeps its own setting.
    """
    import dask
    from distributed import Client, LocalCluster

    if client is not None:
        return client, None, False
    if scheduler:
        probe_scheduler(scheduler, SCHEDULER_TIMEOUT_S)
        try:
            return Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S:g}s"), None, True
        except (OSError, TimeoutError, MemoryError) as exc:
            raise ConnectionError(f"no Dask scheduler at {scheduler}: {type(exc).__name__}: {exc}") from None
    with dask.config.set({"distributed.scheduler.allowed-failures": int(retries)}):
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True, dashboard_address=":0",
                               env=dict(SINGLE_THREAD_ENV), silence_logs=40)
    return Client(cluster), cluster, True
