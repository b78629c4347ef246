"""What the commands share: flags built from the options' schema, errors named by their flags, label values."""

import argparse

import pytest

from meshrecon.cli.common import (add_label_flags, add_option_flags, label_values, named_for_the_command_line,
                                  options_from_args)
from meshrecon.cli.fit import FIT_FLAGS
from meshrecon.fitting.options import FitOptions, option_fields


def _parser(names):
    p = argparse.ArgumentParser(prog="meshrecon test")
    add_label_flags(p)
    add_option_flags(p, names)
    return p


def test_no_flags_give_the_default_options():
    args = _parser(FIT_FLAGS).parse_args([])
    assert options_from_args(args, FIT_FLAGS, myo=2) == FitOptions(myo=2)


def test_each_flag_sets_its_field():
    args = _parser(FIT_FLAGS).parse_args(["--points", "5000", "--cavity-volume", "100", "150", "--skip-checks",
                                          "--shift-lax", "--thickness", "3.5", "--spacing-range", "0.5", "20",
                                          "--optimizer", "mma", "--margin", "12"])
    o = options_from_args(args, FIT_FLAGS, myo=2)
    assert (o.max_points, o.cavity_volume_ml, o.check, o.shift_lax, o.thickness_mm) == (5000, (100.0, 150.0), False, True, 3.5)
    assert (o.spacing_range_mm, o.optimizer, o.margin_mm) == ((0.5, 20.0), "mma", 12.0)


def test_a_refused_value_is_named_by_its_flag():
    args = _parser(FIT_FLAGS).parse_args(["--points", "5"])
    with pytest.raises(ValueError, match=r"^--points: expected an integer"):
        options_from_args(args, FIT_FLAGS, myo=2)
    assert str(named_for_the_command_line(ValueError("shift_sigma_mm: bad"))) == "--shift-sigma: bad"
    assert str(named_for_the_command_line(ValueError("something else: kept"))) == "something else: kept"


def test_the_flags_are_the_schemas_and_grouped_by_it():
    p = _parser(FIT_FLAGS)
    text = p.format_help()
    for f in option_fields(FIT_FLAGS):
        assert f.metadata["flag"] in text
    titles = [g.title for g in p._action_groups]
    assert {"label values", "terms of the objective", "slice-shift correction", "input checks"} <= set(titles)
    with pytest.raises(ValueError, match="options: thickness_weight has no command-line flag"):
        add_option_flags(argparse.ArgumentParser(), ["thickness_weight"])


def test_label_values_from_a_preset_or_the_flags():
    p = _parser(())
    assert label_values(p.parse_args(["--preset", "ukbb"])) == (2, 1, 3)
    assert label_values(p.parse_args(["--preset", "ukbb", "--rv", "4"])) == (2, 1, 4)
    with pytest.raises(ValueError, match=r"--myo: the myocardium label value is required \(or give --preset\)"):
        label_values(p.parse_args([]))
