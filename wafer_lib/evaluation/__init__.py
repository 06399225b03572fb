"""Evaluation: the papers' metrics, their transcribed values, exposure filters and tables.

- :mod:`~wafer_lib.evaluation.metrics`: paper A's metrics 1-8 (Table 1 rows);
- :mod:`~wafer_lib.evaluation.paper_a`: paper A's constants, Table 1 and conclusions, transcribed;
- :mod:`~wafer_lib.evaluation.exposure`: paper B's moving-average and moving-standard-deviation
  exposure filters.

May import: :mod:`wafer_lib.models` only.

:mod:`~wafer_lib.evaluation.tables` renders every table of the book from a pandas data frame.
"""

from wafer_lib import _lazy

__all__ = ["metrics", "paper_a", "exposure", "tables"]


__getattr__, __dir__ = _lazy.submodules(__name__, __all__, globals())
