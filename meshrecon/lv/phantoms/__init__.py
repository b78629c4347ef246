"""Analytic left-ventricle phantoms and the label volumes a scanner would give of them.

A phantom is defined by inequalities in its own frame (mm; long axis ``+z`` from apex to
base, base plane ``z = 0``, septum towards ``+x``), posed in the world by a rotation and
a translation:

* cavity: inside the endocardial spheroid ``(x/a)^2 + (y/b)^2 + ((z + h)/c)^2 <= 1``
  with ``z <= 0``;
* myocardium: inside the epicardial spheroid, outside the endocardial one, ``z <= 0``;
* right ventricle: a crescent against the septum, outside the (dilated) epicardium.

Cavity and wall volumes are known in closed form, so measurements can be checked against
the truth. End-systole shrinks the cavity, thickens the wall and shortens the ventricle.

Acquisitions return :class:`~meshrecon.io.volumes.LabelVolume` objects (labels
0 background, 1 cavity, 2 myocardium, 3 right ventricle by default): a dense stack, a
sparse short-axis stack on planes perpendicular to the long axis, and long-axis single
slices (four- and two-chamber-like), with optional breath-hold shifts and label noise.
"""

from .shape import LABELS, Phantom, end_diastole
from .motion import end_systole, contraction, cardiac_cycle, cycle_strains, surface_motion
from .acquisition import cine_stack, cine_lax, dense_stack, sax_stack, breath_hold_shifts, LAX_VIEWS, lax_slice
from .datasets import CINE_SAMPLE, realistic_case, write_sample_set, cohort_subject, write_phantom_cohort

__all__ = ["breath_hold_shifts", "cohort_subject", "write_phantom_cohort", "surface_motion", "LABELS", "Phantom",
           "end_diastole", "end_systole", "dense_stack", "sax_stack", "lax_slice", "write_sample_set", "contraction",
           "cardiac_cycle", "cycle_strains", "cine_stack", "cine_lax", "realistic_case", "LAX_VIEWS", "CINE_SAMPLE"]
