"""Evaluation: the papers' metrics, their transcribed values, exposure filters and tables.

- :mod:`~wafer_lib.evaluation.metrics`: paper A's metrics 1-8 (Table 1 rows);
- :mod:`~wafer_lib.evaluation.paper_a`: paper A's constants, Table 1 and conclusions, transcribed;
- :mod:`~wafer_lib.evaluation.exposure`: paper B's moving-average and moving-standard-deviation
  exposure filters.

May import: :mod:`wafer_lib.models` only.

:mod:`~wafer_lib.evaluation.tables` renders every table of the book from a pandas data frame.
"""

__all__ = ["metrics", "paper_a", "exposure", "tables"]


def __getattr__(name: str):
    # Submodules load on first use: importing one module does not import (and compile)
    # the whole package.
    if name in __all__:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
