"""Experiments: the protocols that put a method on a machine, evaluate it and judge the claims.

- :mod:`~wafer_lib.experiments.protocol`: the common evaluation protocol of paper A (seeds,
  metric means over evaluation trials);
- :mod:`~wafer_lib.experiments.ilc`: learning runs of the ILC laws on a machine, evaluation,
  operation counts;
- :mod:`~wafer_lib.experiments.ilc_chapter`: the ILC chapter (paper A Eqs 8-17) as one run;
- :mod:`~wafer_lib.experiments.feedforward_tuning`: the iterative feedforward tuning chapter
  (paper A Eqs 18-21) as one run;
- :mod:`~wafer_lib.experiments.adaptive`: the adaptive feedforward chapter's run (settings,
  studies, tables, checks) and what only the truth can tell about the adaptive law;
- :mod:`~wafer_lib.experiments.comparison`: paper A's comparison (Table 1, learned
  feedforwards, the studies);
- :mod:`~wafer_lib.experiments.stage_a`: the stage chapter's run (paper A's loop, reference and
  baseline trials);
- :mod:`~wafer_lib.experiments.benchmarks`: the speed benchmarks of the book's Performance page;
- :mod:`~wafer_lib.experiments.constrained_ift`: paper B's chapter (FRF, constrained IFT,
  Figs 3-10) as one run;
- :mod:`~wafer_lib.experiments.safety`: the safety harness, the machine's own count of the
  experiments a method ran (unstable, tripped), read around the method's run;
- :mod:`~wafer_lib.experiments.claims_b`: paper B's claims as data.

May import: everything except :mod:`wafer_lib.figures` (experiments compute, they do not draw).

The framework every chapter run shares: :mod:`~wafer_lib.experiments.settings` (frozen
settings whose fields carry their allowed ranges), :mod:`~wafer_lib.experiments.records`
(typed results saved and loaded with one schema) and :mod:`~wafer_lib.experiments.claims` (the
papers' conclusions as data, judged into verdicts).
"""

__all__ = [
    "protocol",
    "ilc",
    "ilc_chapter",
    "feedforward_tuning",
    "adaptive",
    "comparison",
    "stage_a",
    "benchmarks",
    "settings",
    "records",
    "claims",
    "constrained_ift",
    "safety",
    "claims_b",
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
