"""What the commands share: output checks, label values, option errors named by their flags."""

from __future__ import annotations

import argparse
import json

__all__ = ["add_label_flags", "add_option_flags", "options_from_args", "check_out", "label_values", "nifti_inputs",
           "named_for_the_command_line", "fit_options", "is_biv", "write_json_or_print", "view_angles"]


def add_label_flags(p) -> None:
    """``--myo``, ``--cavity``, ``--rv`` and ``--preset``: the label values of a command's inputs."""
    from ..fitting.options import OPTION_GROUPS, PRESETS

    g = _group(p, OPTION_GROUPS["labels"])
    g.add_argument("--myo", type=int, help="myocardium label value")
    g.add_argument("--cavity", type=int, help="LV cavity label value (orientation and volumes)")
    g.add_argument("--rv", type=int, help="right-ventricle (cavity) label value (septal orientation; both ventricles)")
    g.add_argument("--preset", choices=sorted(PRESETS), help="label values of a public dataset")


def _group(p, title: str):
    """The argument group ``title`` of parser ``p`` (made if it has none)."""
    return next((g for g in p._action_groups if g.title == title), None) or p.add_argument_group(title)


def check_out(path, kind, force, name="--out"):
    """Fail before the work, not after: the output must be writable (see io.atomic.check_output)."""
    from ..io.atomic import check_output

    return check_output(path, kind=kind, force=force, name=name)


def label_values(args):
    from ..fitting import PRESETS

    myo, cavity, rv = PRESETS[args.preset] if args.preset else (None, None, None)
    myo = args.myo if args.myo is not None else myo
    cavity = args.cavity if args.cavity is not None else cavity
    rv = args.rv if args.rv is not None else rv
    if myo is None:
        raise ValueError("--myo: the myocardium label value is required (or give --preset)")
    return myo, cavity, rv


def nifti_inputs(paths, option="INPUT"):
    """The command line reads NIfTI only: a ``.npy`` has no voxel size or orientation."""
    for p in paths:
        if str(p).lower().endswith(".npy"):
            raise ValueError(f"{option} {p}: a .npy array carries no voxel size or orientation; the command line "
                             "reads NIfTI (.nii, .nii.gz) label files. Save it as NIfTI with its affine "
                             "(meshrecon.io.write_labels), or fit from Python with read_labels(path, spacing=...)")
    return paths


def add_option_flags(p, names) -> None:
    """The flags of the :class:`~meshrecon.fitting.FitOptions` fields ``names``, built from their schema
    (:func:`meshrecon.fitting.options.option_fields`), one argparse group per option group."""
    from ..fitting.options import OPTION_GROUPS, option_fields

    for f in option_fields(names):
        m = dict(f.metadata)
        if m["flag"] is None:
            raise ValueError(f"options: {f.name} has no command-line flag")
        group = _group(p, OPTION_GROUPS[m.pop("group")])
        flag, text = m.pop("flag"), m.pop("help")
        kw = {"dest": f.name, "help": text}
        if m.pop("inverse", False):
            kw.update(action="store_false", default=f.default)
        elif isinstance(f.default, bool):
            kw.update(action="store_true", default=f.default)
        else:
            default = f.default
            if isinstance(default, tuple):
                kw.update(nargs=len(default), type=type(default[0]), default=list(default))
            elif default is not None:
                kw.update(type=type(default), default=default)
            kw.update(m)
        group.add_argument(flag, **kw)


def options_from_args(args, names, **fixed):
    """:class:`~meshrecon.fitting.FitOptions` from the parsed flags of the fields ``names`` and the values
    ``fixed`` (labels, progress); a refused value is reported under its flag."""
    kw = {n: tuple(v) if isinstance(v, list) else v for n, v in ((n, getattr(args, n)) for n in names)}
    return fit_options(**kw, **fixed)


def _option_of_field() -> dict:
    from ..fitting.options import option_fields

    flags = {f.name: f.metadata["flag"] for f in option_fields() if f.metadata["flag"]}
    return {**flags, "smoothness_weight": "--smoothness", "volume_band_pct": "--volume-band", "ed": "--ed", "es": "--es",
            "ed and es": "--ed and --es", "labels": "--myo, --cavity, --rv and --rv-myo"}


def named_for_the_command_line(exc):
    """``exc`` (a ValueError) re-raised with its leading Python field name replaced by the CLI option."""
    text = str(exc)
    head, sep, rest = text.partition(": ")
    flags = _option_of_field()
    if sep and head in flags:
        return type(exc)(f"{flags[head]}: {rest}")
    return exc


def fit_options(**kw):
    from ..fitting import FitOptions

    try:
        return FitOptions(**kw)
    except ValueError as exc:
        raise named_for_the_command_line(exc) from None


def is_biv(args, rv, what: str) -> bool:
    """Whether ``args`` ask for both ventricles (``--template biv``), with the labels that needs."""
    biv = args.template == "biv"
    if biv and rv is None:
        raise ValueError(f"--template biv: the biventricular {what} needs the RV cavity's label value; give --rv V or "
                         "a --preset")
    if not biv and args.rv_myo is not None:
        raise ValueError(f"--rv-myo: the RV myocardium is fitted by the biventricular {what}; add --template biv")
    return biv


def write_json_or_print(obj, out=None):
    from ..io.atomic import json_safe

    text = json.dumps(json_safe(obj), indent=2, allow_nan=False)
    if out:
        from ..io.atomic import atomic_path

        with atomic_path(out) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
    print(text)


def view_angles(text: str) -> tuple:
    """``--views``: one ``ELEVATION,AZIMUTH`` pair in degrees."""
    parts = text.split(",")
    try:
        if len(parts) == 2:
            return tuple(float(x) for x in parts)
    except ValueError:
        pass
    raise argparse.ArgumentTypeError(f"expected ELEVATION,AZIMUTH in degrees (e.g. 15,-60), got {text!r}")
