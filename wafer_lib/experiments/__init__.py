"""Experiments: the protocols that put a method on a machine, evaluate it and judge the claims.

- :mod:`~wafer_lib.experiments.protocol`: the common evaluation protocol of paper A (seeds,
  metric means over evaluation trials);
- :mod:`~wafer_lib.experiments.ilc`: learning runs of the ILC laws on a machine, evaluation,
  operation counts;
- :mod:`~wafer_lib.experiments.adaptive`: what only the truth can tell about the adaptive law;
- :mod:`~wafer_lib.experiments.comparison`: paper A's comparison (Table 1, learned
  feedforwards, the studies);
- :mod:`~wafer_lib.experiments.benchmarks`: the speed benchmarks of the book's Performance page.

May import: everything except :mod:`wafer_lib.figures` (experiments compute, they do not draw).

The framework every chapter run shares: :mod:`~wafer_lib.experiments.settings` (frozen
settings whose fields carry their allowed ranges), :mod:`~wafer_lib.experiments.records`
(typed results saved and loaded with one schema) and :mod:`~wafer_lib.experiments.claims` (the
papers' conclusions as data, judged into verdicts).
"""

__all__ = [
    "protocol",
    "ilc",
    "adaptive",
    "comparison",
    "benchmarks",
    "settings",
    "records",
    "claims",
]


def __getattr__(name: str):
    # Submodules load on first use: importing one module does not import (and compile)
    # the whole package.
    if name in __all__:
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
