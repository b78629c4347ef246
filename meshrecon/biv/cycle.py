"""A biventricular cardiac cycle: the LV cycle as :func:`meshrecon.cycle.fit_cycle` fits it, then the RV.

The LV is fitted first, exactly as the LV-only cycle (frame by frame, warm-started, then the
joint refinement). The RV cavity is then fitted beside every frame's LV, every frame from the
RV template (the whole continuation, :func:`meshrecon.biv.fit.fit_rv`), not warm-started: a
warm start keeps the previous frame's RV where no plane cuts it. On the 25-frame biv-me cine
(6 short-axis and 5 long-axis planes) the RV started from the previous frame ended 14.5 % above
the truth at end-systole (RVEF 50.2 for 54.9 %) with two stages of 72 and 48 evaluations, and
12 % above with one stage of 24; started from the template every frame, 5.4 % below (RVEF 57.2).
One RV template and basis serve every frame, so RV vertex ``i`` is the same template point in
every frame.

From the RV meshes: the RV volume curve, RVEDV and RVESV (the largest and smallest RV volume
over the frames), RVSV, RVEF and the free-wall GLS (:mod:`meshrecon.biv.function`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

from ..cycle.fit import CycleResult, fit_cycle
from ..fitting.options import FitOptions
from .fit import fit_rv, fit_rv_wall, rv_basis, rv_faces_for, rv_samples
from .function import rv_function
from .template import BivTemplate, biv_template

__all__ = ["BivCycleResult", "fit_biv_cycle"]


@dataclass
class BivCycleResult:
    """The fitted biventricular sequence: the LV cycle and every frame's RV cavity."""

    lv: CycleResult
    rv: list
    template: BivTemplate
    rv_label: int
    seconds: float = 0.0
    notes: list = field(default_factory=list)

    @property
    def frames(self) -> list:
        return self.lv.frames

    def rv_function(self) -> dict:
        """RV volumes, EF and free-wall GLS over the frames (:func:`meshrecon.biv.function.rv_function`)."""
        return rv_function([(r.V, r.F) for r in self.rv], self.template.rv)


def fit_biv_cycle(views, options: FitOptions, frames=None, progress=None, lv_progress=None, **cycle) -> BivCycleResult:
    """Fit both ventricles in every selected frame of a cine study.

    Parameters
    ----------
    views, options, frames
        As :func:`meshrecon.cycle.fit_cycle`; ``options.rv`` is the RV cavity's label (required).
    progress : callable, optional
        ``progress(k, n, rv_fit)`` after every frame's RV.
    lv_progress : callable, optional
        The LV cycle's ``progress`` (:func:`~meshrecon.cycle.fit_cycle`).
    **cycle
        Passed to :func:`~meshrecon.cycle.fit_cycle` (``ed``, ``es``, ``joint``, ``periodic``, ...).
    """
    if options.rv is None:
        raise ValueError("rv: the biventricular cycle needs the RV cavity's label value (--rv V, FitOptions.rv); "
                         "got none")
    views = [list(v) for v in views]
    t0 = time.perf_counter()
    if options.template not in ("lv", "biv"):
        raise ValueError(f"template: the biventricular cycle uses the canonical LV beside its RV ('biv'); got "
                         f"{options.template!r}")
    lv = fit_cycle(views, replace(options, template="lv"), frames=frames, progress=lv_progress, **cycle)
    frames = lv.frames
    first = lv.results[0]
    template = biv_template(rv_faces=rv_faces_for(first.template.n_faces), lv=first.template)
    basis = rv_basis(template, first.options.modes)
    fits = []
    for k, (f, r) in enumerate(zip(frames, lv.results)):
        samples = rv_samples([v[f] for v in views], r, options.rv)
        rv = fit_rv(template, r, samples, first.options, basis=basis)
        if options.rv_myo is not None:
            rv.wall = fit_rv_wall(template, rv, rv_samples([v[f] for v in views], r, options.rv_myo, options.margin_mm),
                                  options)
        fits.append(rv)
        if progress is not None:
            progress(k, len(frames), rv)
    notes = ["RV: every frame fitted from the RV template beside that frame's LV (module notes)"]
    return BivCycleResult(lv=lv, rv=fits, template=template, rv_label=int(options.rv),
                          seconds=time.perf_counter() - t0, notes=notes)
