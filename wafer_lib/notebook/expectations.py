"""The notebooks' checks of their claims: assertions in the book's runs, reports in re-runs.

Each chapter checks what it states (a paper's conclusion reproduced or not, a bound that must
hold, a mechanism the prose explains). In the book's own runs (``make book``, and nbval's
re-runs of them) a check that fails stops the notebook, so a change to the library that breaks
a statement of the book cannot pass CI. A reader who re-runs a chapter with other parameters
asks a new question, and a check may then fail as a finding: there it is printed, the run goes
on, and :meth:`Expectations.report` lists every check that did not hold.

>>> expect = Expectations(strict=False)
>>> expect(1 + 1 == 2, "arithmetic")
True
>>> expect(2 < 1, "two is less than one")
[check not holding at these parameters] two is less than one
False
>>> expect.report()
1 of 2 checks did not hold at these parameters:
- two is less than one
>>> Expectations(strict=True)(2 < 1, "two is less than one")
Traceback (most recent call last):
...
AssertionError: two is less than one
>>> Expectations(strict=True).each({"a bound holds": True, "an error falls": False})
Traceback (most recent call last):
...
AssertionError: an error falls
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from typing import Any

from wafer_lib.notebook.parameters import book_run

__all__ = ["Expectations"]


def _book_build() -> bool:
    """True when ``WAFER_BOOK_RUN=1``: this is one of the book's builds (Makefile, nbval)."""
    flag = os.environ.get("WAFER_BOOK_RUN", "")
    if flag not in ("", "0", "1"):
        raise ValueError(f"WAFER_BOOK_RUN must be 0 or 1 (or unset), got {flag!r}")
    return flag == "1"


class Expectations:
    """Callable check: ``expect(condition, message)``.

    ``strict`` (the book's parameter sets, see :func:`wafer_lib.notebook.parameters.book_run`): a
    false condition raises ``AssertionError(message)``. Otherwise it prints the message, is recorded
    in ``failures`` and returns False.
    """

    def __init__(self, strict: bool) -> None:
        if not isinstance(strict, bool):
            raise ValueError(f"strict must be True or False, got {strict!r}")
        self.strict = strict
        self.checked = 0
        self.failures: list[str] = []

    @classmethod
    def for_run(cls, notebook: str, namespace: MutableMapping[str, Any]) -> Expectations:
        """The checks of one run of ``notebook``: strict at the book's parameter sets
        (:func:`wafer_lib.notebook.parameters.book_run`), and whenever ``WAFER_BOOK_RUN=1`` (the
        Makefile sets it for the book's papermill runs and nbval), so that a book built with
        other parameters asserts its claims too instead of merely printing them.
        """
        return cls(strict=_book_build() or book_run(notebook, namespace))

    def relax_unless(self, inputs_are_the_books: bool, reason: str) -> None:
        """Make the checks findings if a run's inputs (other runs' results) are not the book's.

        A notebook that reads other runs (the comparison) asserts its claims only on the book's
        own runs; on a reader's re-runs they are findings, whatever its own parameters. With
        ``WAFER_BOOK_RUN=1`` (a book build) the checks stay strict.
        """
        if self.strict and not inputs_are_the_books and not _book_build():
            self.strict = False
            print(f"checks reported, not asserted: {reason}")

    def __call__(self, condition: Any, message: Any = "check failed") -> bool:
        self.checked += 1
        if bool(condition):
            return True
        if self.strict:
            raise AssertionError(str(message))
        self._record(str(message))
        return False

    def each(self, checks: Mapping[str, Any]) -> bool:
        """Check every ``description: condition`` of ``checks``; True if all hold.

        Each failing description is a message of its own (strict: all of them, one per line,
        in one AssertionError, so the error names every check that failed).
        """
        if not isinstance(checks, Mapping) or not checks:
            raise ValueError(f"checks must be a non-empty mapping, got {checks!r}")
        failing = [str(text) for text, ok in checks.items() if not bool(ok)]
        self.checked += len(checks)
        if failing and self.strict:
            raise AssertionError("\n".join(failing))
        for text in failing:
            self._record(text)
        return not failing

    def _record(self, text: str) -> None:
        self.failures.append(text)
        print(f"[check not holding at these parameters] {text}")

    def report(self) -> None:
        """Print the checks that did not hold; nothing when all held."""
        if self.failures:
            print(
                f"{len(self.failures)} of {self.checked} checks did not hold at these parameters:"
            )
            for text in self.failures:
                print(f"- {text}")
