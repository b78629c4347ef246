"""Quality-control pages people can look at: ``report.html`` of a fit or a cycle, ``index.html`` of a batch.

Jinja2 templates (``templates/``), pictures from :mod:`meshrecon.report.figures`, QC flags by the
explicit rules of :mod:`meshrecon.report.qc`; plotly for the 3-D views and the batch's plots.
"""

from .pages import (PLOTLY_FILE, ensure_plotly, page_kind, write_batch_index, write_cycle_page, write_fit_page,
                    write_page)
from .qc import qc_flags

__all__ = ["PLOTLY_FILE", "ensure_plotly", "page_kind", "write_batch_index", "write_cycle_page", "write_fit_page",
           "write_page", "qc_flags"]
