"""What a fit or a cycle leaves behind, above fitting, evaluation and viz: the reports, the output folders
(written all or nothing) and the reading of a fit folder back. Generic atomic helpers stay in
:mod:`meshrecon.io.atomic`."""

from .base import base_summary
from .biv import biv_report, write_biv_cycle_outputs, write_biv_outputs
from .cycle import write_cycle_outputs
from .fit import fit_report, write_fit_outputs
from .folder import FitFolder, read_fit_folder

__all__ = ["base_summary", "fit_report", "write_fit_outputs", "write_cycle_outputs", "biv_report", "write_biv_outputs",
           "write_biv_cycle_outputs", "FitFolder", "read_fit_folder"]
