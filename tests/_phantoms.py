"""The end-diastole phantom's inputs that several files fit with the same options (``conftest.phantom_fit``)."""

from meshrecon.lv.phantoms import dense_stack, lax_slice, sax_stack


def lv_inputs(ph, name):
    """``"sax5"`` (5 short-axis slices of ``ph``), ``"dense"`` (its dense label) or ``"sax5+lax"`` (the 5 slices
    and the 4ch and 2ch planes)."""
    if name == "dense":
        return [dense_stack(ph)]
    sax = [sax_stack(ph, n_slices=5)]
    return sax if name == "sax5" else [*sax, lax_slice(ph, "4ch"), lax_slice(ph, "2ch")]
