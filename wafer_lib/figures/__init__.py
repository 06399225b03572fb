"""Figures: every figure of the book comes from one function here; they draw results.

- :mod:`~wafer_lib.figures.stage_a`: paper A's stage, loop and trials (Figs 2-5 and 6-8);
- :mod:`~wafer_lib.figures.ilc`, :mod:`~wafer_lib.figures.fftune`,
  :mod:`~wafer_lib.figures.adaptive`: the method chapters of paper A;
- :mod:`~wafer_lib.figures.stage_b`: paper B's Figs 3-10;
- :mod:`~wafer_lib.figures.diagrams`: the block diagrams (schemdraw).

The only package that imports matplotlib. It never imports :mod:`wafer_lib.machines` or
:mod:`wafer_lib.experiments`: a figure takes computed results and runs no simulation.
"""

__all__ = ["stage_a", "ilc", "fftune", "adaptive", "stage_b", "diagrams"]


def __getattr__(name: str):
    # Submodules load on first use: importing one module does not import (and compile)
    # the whole package.
    if name in __all__:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
