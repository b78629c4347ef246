"""SIGINT and SIGTERM as an exception, and the record that one arrived.

The command line turns both signals into :class:`Interrupted` (a ``KeyboardInterrupt``), so every
clean-up path runs as for Ctrl-C. A signal can still be lost on its way up: while a compiled
extension initialises, pybind11 turns the ``KeyboardInterrupt`` into an ``ImportError``, which a
library's optional import may catch and go on. So the signal is also recorded (:data:`RECEIVED`),
and every atomic output checks the record before it renames itself into place
(:func:`raise_if_received`): an interrupted command writes nothing, even where its exception was
swallowed.
"""

from __future__ import annotations

import signal

__all__ = ["Interrupted", "RECEIVED", "raise_if_received"]


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM received: unwinds like Ctrl-C, so every clean-up path runs."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


#: The signals received by this process's command so far (the command line clears it when it starts).
RECEIVED: list = []


def raise_if_received() -> None:
    """Raise :class:`Interrupted` if a signal was received (and its exception lost on the way)."""
    if RECEIVED:
        raise Interrupted(RECEIVED[0])
