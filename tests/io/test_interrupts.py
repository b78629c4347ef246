"""A signal recorded: every atomic output stops at its rename, even where the interrupt's exception was lost."""

import os

import pytest

from _cli import entries


def test_a_signal_whose_exception_was_lost_still_writes_nothing(tmp_path, monkeypatch):
    """pybind11 turns a KeyboardInterrupt raised while an extension initialises into an ImportError, which a
    library's optional import may swallow, and the command ran on: the signal's record stops every atomic
    output at its rename."""
    import signal

    from meshrecon.io import interrupts
    from meshrecon.io.atomic import atomic_path, output_folder

    monkeypatch.setattr(interrupts, "RECEIVED", [signal.SIGTERM])
    with pytest.raises(interrupts.Interrupted) as info:
        with output_folder(tmp_path / "o") as tmp:
            open(os.path.join(tmp, "mesh.ply"), "w").close()
    assert info.value.signum == signal.SIGTERM
    with pytest.raises(interrupts.Interrupted):
        with atomic_path(tmp_path / "f.json") as tmp:
            open(tmp, "w").close()
    assert entries(tmp_path) == []  # no output, no temporary left
