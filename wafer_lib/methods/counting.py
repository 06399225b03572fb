"""Operation counts of the methods (paper A, Table 1 row 8), one type for all of them.

Every method's ``operation_count(...)`` returns an :class:`OperationCount`: the scalar
additions and multiplications it needs once per reference (``offline``), per learning
iteration or per trial (``per_iteration``), and the number of iterations ``L``, counted from
the code's own operations. Paper A's formulas for the same row (``2NL``, ``(20N + 210)L``,
``40N``) are transcribed in :func:`wafer_lib.evaluation.paper_a.operations_count`.

>>> c = OperationCount(per_iteration=10, offline=5, iterations=3)
>>> c.total
35
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["OperationCount"]


@dataclass(frozen=True)
class OperationCount:
    """Scalar additions and multiplications of one method run (Table 1, row 8)."""

    per_iteration: int  # operations of one update (gradient, R, solve, step)
    offline: int  # once per reference (e.g. basis signals, a model filter, a design)
    iterations: int  # L (1 for a method that runs once)

    @property
    def total(self) -> int:
        """``offline + L * per_iteration``."""
        return self.offline + self.iterations * self.per_iteration
