"""The cardiac cycle: cine label inputs fitted frame by frame with one template, curves and strains."""

from .fit import WARM_STAGES, CycleResult, fit_cycle
from .strain import global_strains, section_length, wall_lengths

__all__ = ["WARM_STAGES", "CycleResult", "fit_cycle", "global_strains", "section_length", "wall_lengths"]
