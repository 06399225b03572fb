"""The book's plumbing: notebook parameters, checks, results on disk.

- :mod:`~wafer_lib.notebook.parameters`: every notebook's parameters, their defaults and
  allowed ranges, checked before a kernel starts and again in the notebook;
- :mod:`~wafer_lib.notebook.expectations`: a chapter's checks, assertions at the book's
  parameters and findings elsewhere;
- :mod:`~wafer_lib.notebook.results`: the provenance of a run (versions, commit);
- :mod:`~wafer_lib.notebook.chapter`: the calls every chapter makes (``start``: check the
  parameters and set up the checks; glue a mapping; show a table; save the run).
"""

from wafer_lib import _lazy

__all__ = ["parameters", "expectations", "results", "chapter"]


__getattr__, __dir__ = _lazy.submodules(__name__, __all__, globals())
