"""Reading a manifest: every error names the row and the column."""

import pandas as pd
import pytest

from meshrecon.batch import read_manifest


def test_manifest_errors(tmp_path):
    good = {"subject": ["a"], "ed_sax": ["a.nii.gz"], "preset": ["ukbb"]}
    read_manifest(pd.DataFrame(good))
    for change, msg in (({"subject": ["a"], "preset": ["ukbb"]}, "'ed_sax' is required"),
                        ({**good, "subject": [".."]}, "not usable as a folder name"),
                        ({**good, "preset": ["xyz"]}, "preset 'xyz'"),
                        ({**good, "preset": [""]}, "give a preset"),
                        ({**good, "options": ["{bad"]}, "options are not JSON"),
                        ({**good, "options": ['{"colour": 1}']}, "unknown option"),
                        ({**good, "extra": ["1"]}, "unknown column")):
        with pytest.raises(ValueError, match=msg):
            read_manifest(pd.DataFrame(change))
    with pytest.raises(ValueError, match="listed twice"):
        read_manifest(pd.DataFrame({"subject": ["a", "a"], "ed_sax": ["x", "y"], "preset": ["ukbb"] * 2}))
