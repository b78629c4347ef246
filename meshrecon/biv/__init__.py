"""Both ventricles: a biventricular template, its fit to LV and RV labels, RV volumes and function.

* :mod:`~meshrecon.biv.template`: the RV cavity template beside the LV's (:func:`biv_template`);
* :mod:`~meshrecon.biv.terms`: the separation of the RV from the LV;
* :mod:`~meshrecon.biv.wall`: the RV free wall's outer surface and thickness field;
* :mod:`~meshrecon.biv.fit`: the fit of one frame (:func:`fit_biv`), :mod:`~meshrecon.biv.cycle` of a cine;
* :mod:`~meshrecon.biv.surfaces`: the closed surfaces biv-me exports (LV and RV endocardium, epicardium);
* :mod:`~meshrecon.biv.function`: RVEDV, RVESV, RVEF and free-wall strain;
* :mod:`~meshrecon.biv.phantom`: an analytic biventricular phantom.

What a fit or a cycle writes is :mod:`meshrecon.outputs.biv`.
"""

from .cycle import BivCycleResult, fit_biv_cycle
from .fit import BivResult, RVFit, fit_biv
from .function import rv_function
from .phantom import BivPhantom, biv_phantom
from .template import BivTemplate, RVShape, biv_template, rv_template

__all__ = ["BivCycleResult", "fit_biv_cycle", "BivResult", "RVFit", "fit_biv", "rv_function", "BivPhantom", "biv_phantom",
           "BivTemplate", "RVShape", "biv_template", "rv_template"]
