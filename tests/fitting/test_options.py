"""The options of a fit and their schema: every field described once (group, flag, help), grouped for the
report, and every bad value refused with its name, what was expected and what was found."""

import dataclasses

import pytest

from meshrecon.fitting.options import (DEFAULT_STAGES, OPTION_GROUPS, FitOptions, option_fields, options_by_group,
                                       options_dict)


def test_every_field_is_described_once():
    fields = option_fields()
    assert [f.name for f in fields] == [f.name for f in dataclasses.fields(FitOptions)]
    flags = [f.metadata["flag"] for f in fields if f.metadata["flag"]]
    assert len(flags) == len(set(flags)) and all(fl.startswith("--") for fl in flags)
    for f in fields:
        assert f.metadata["group"] in OPTION_GROUPS and f.metadata["help"], f.name


def test_the_groups_hold_every_option_once():
    o = FitOptions(myo=2, cavity=1, thickness_mm=3.0, shifts="none")
    g = options_by_group(o)
    assert list(g) == list(OPTION_GROUPS)
    names = [n for group in g.values() for n in group]
    assert sorted(names) == sorted(options_dict(o)) and len(names) == len(set(names))
    assert g["labels"]["cavity"] == 1 and g["terms"]["thickness_mm"] == 3.0 and g["shifts"]["shifts"] == "none"
    assert option_fields(group="shifts") == [f for f in option_fields() if f.name in ("shifts", "shift_sigma_mm", "shift_lax")]


def test_unknown_fields_are_named():
    with pytest.raises(ValueError, match=r"options: unknown FitOptions field\(s\) \['thickness'\]"):
        option_fields(["faces", "thickness"])


def test_the_report_records_every_option_and_the_stages():
    d = options_dict(FitOptions(myo=2))
    assert d["myo"] == 2 and d["stages"][0] == dataclasses.asdict(DEFAULT_STAGES[0])
    assert FitOptions(**{**d, "stages": DEFAULT_STAGES}) == FitOptions(myo=2)  # a report's options rebuild the fit's


@pytest.mark.parametrize("kw, msg", [
    (dict(cavity=2), "labels: myo, cavity, rv and rv_myo must differ"),
    (dict(optimizer="adam"), "optimizer"),
    (dict(faces=10), "faces"),
    (dict(shift_sigma_mm=0.0), "shift_sigma_mm: the prior's standard deviation must be a positive number"),
    (dict(cavity_volume_ml=(120.0, 100.0)), r"cavity_volume_ml: expected bounds 0 < low <= high \(ml\), got \(120.0, 100.0\)"),
    (dict(rv_wall_mm=(3.0, 20.0)), "rv_wall_mm: expected a band 0 < low <= high <= 15"),
    (dict(spacing_range_mm=(2.0, 1.0)), "spacing_range_mm: expected 0 < low < high"),
])
def test_bad_values_are_refused_by_name(kw, msg):
    with pytest.raises(ValueError, match=msg):
        FitOptions(myo=2, **kw)


def test_a_label_that_is_no_integer_is_refused():
    with pytest.raises(TypeError, match="cavity: expected an integer label value, got 1.5"):
        FitOptions(myo=2, cavity=1.5)
