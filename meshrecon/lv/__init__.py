"""The left ventricle: the canonical template (its procedural mesh, its cavity), analytic phantoms, clinical measures, shipped sample data."""

from . import phantoms
from .cavity import cavity_mesh
from .clinical import clinical_measures, strains, volumes
from .phantoms import Phantom, dense_stack, end_diastole, end_systole, lax_slice, sax_stack, write_sample_set
from .sample_data import sample_folder, sample_paths
from .template import (
    REGION_BASE,
    REGION_ENDO,
    REGION_EPI,
    AnatomicalFrame,
    LVShape,
    Template,
    load_template,
    lv_template,
)

__all__ = [
    "phantoms", "clinical_measures", "strains", "volumes",
    "Phantom", "dense_stack", "end_diastole", "end_systole", "lax_slice", "sax_stack", "write_sample_set",
    "sample_folder", "sample_paths",
    "REGION_BASE", "REGION_ENDO", "REGION_EPI", "AnatomicalFrame", "LVShape", "Template", "cavity_mesh", "load_template",
    "lv_template",
]
