"""The book's plumbing: notebook parameters, checks, results on disk.

- :mod:`~wafer_lib.notebook.parameters`: every notebook's parameters, their defaults and
  allowed ranges, checked before a kernel starts and again in the notebook;
- :mod:`~wafer_lib.notebook.expectations`: a chapter's checks, assertions at the book's
  parameters and findings elsewhere;
- :mod:`~wafer_lib.notebook.results`: ``metrics.json``, signals and provenance on disk;
- :mod:`~wafer_lib.notebook.chapter`: the calls every chapter makes (``start``: check the
  parameters and set up the checks; glue a mapping; show a table).
"""

__all__ = ["parameters", "expectations", "results", "chapter"]


def __getattr__(name: str):
    # Submodules load on first use: importing one module does not import (and compile)
    # the whole package.
    if name in __all__:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
