"""The tuning methods of both papers; they see experiment data, measured FRFs and nominal models.

- :mod:`~wafer_lib.methods.ilc` and :mod:`~wafer_lib.methods.lifted`: P-type, inverse-model and
  norm-optimal ILC with a Q-filter, their lifted operators and convergence certificates
  (paper A, Eqs 8-17);
- :mod:`~wafer_lib.methods.fftune`: iterative feedforward tuning with the ripple compensator
  (paper A, Eqs 18-21);
- :mod:`~wafer_lib.methods.adaptive`: the sliding-surface adaptive feedforward (paper A,
  Eqs 22-26);
- :mod:`~wafer_lib.methods.ift`: iterative feedback tuning from three experiments per iteration
  (paper B, Sec. III);
- :mod:`~wafer_lib.methods.cift`: constrained IFT with the FRF-based sensitivity penalty
  (paper B, Sec. IV);
- :mod:`~wafer_lib.methods.counting`: the operation count every method reports (Table 1,
  row 8).

May import: :mod:`wafer_lib.models` only. A method never imports :mod:`wafer_lib.machines`: it
drives a machine through the run interface it is handed (``tests/test_architecture.py``).
"""

from wafer_lib import _lazy

__all__ = ["ilc", "lifted", "fftune", "adaptive", "ift", "cift", "counting"]


__getattr__, __dir__ = _lazy.submodules(__name__, __all__, globals())
