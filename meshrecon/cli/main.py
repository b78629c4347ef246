"""``meshrecon``: the parser of every command, and ``main``: signals, one-line errors, exit codes."""

from __future__ import annotations

import argparse
import os
import signal
import sys

from .fit import register_template, register_fit, register_demo
from .cycle import register_cycle
from .measures import register_evaluate, register_baseline, register_clinical, register_benchmark
from .render import register_render
from .volume import register_volume
from .report import register_report
from .batch import register_batch
from ..io.interrupts import RECEIVED, Interrupted, raise_if_received

__all__ = ["main", "build_parser", "Interrupted", "COMMANDS"]

#: The sub-commands, in the order ``meshrecon --help`` lists them.
COMMANDS = (register_template, register_fit, register_cycle, register_demo, register_render, register_evaluate,
            register_baseline, register_clinical, register_volume, register_report, register_batch, register_benchmark)


def _on_signal(signum, frame):
    # the first signal unwinds; further ones are ignored so the clean-up itself is not cut short
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    RECEIVED.append(signum)
    raise Interrupted(signum)


def build_parser() -> argparse.ArgumentParser:
    """The ``meshrecon`` parser: every sub-command's arguments from its module."""
    from .. import __version__

    p = argparse.ArgumentParser(
        prog="meshrecon",
        description="Smooth, watertight template meshes of anatomy from segmentation labels (units: mm, world frame).",
    )
    p.add_argument("--version", action="version", version=f"meshrecon {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for register in COMMANDS:
        register(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    RECEIVED.clear()
    try:
        try:
            rc = int(args.func(args) or 0)
            raise_if_received()  # a signal whose exception a library swallowed (io.interrupts)
            return rc
        except Exception as exc:
            # a signal's KeyboardInterrupt that a compiled extension turned into another error
            # (pybind11 makes it "ImportError: initialization failed" during an import)
            if RECEIVED:
                raise Interrupted(RECEIVED[0]) from exc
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
        if RECEIVED:
            # a real signal: everything is cleaned up; leave now, before the interpreter's shutdown
            # runs the exit handlers of half-initialised extensions (Open3D's sets exit code 1)
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(128 + int(signum))
        return 128 + int(signum)
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        RECEIVED.clear()  # so later writes in this process (a notebook's, a test's) are not refused


def _one_line(exc) -> str:
    """An exception as one line; OS errors as ``path: reason`` rather than ``[Errno 13] ...``."""
    text = str(exc)
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}" if exc.filename is not None else exc.strerror
    return " ".join(text.split())
