"""Provenance of a run: the Python, package versions and commit that computed a result.

Every chapter saves its typed run with :func:`wafer_lib.notebook.chapter.save`, which writes
``provenance.json`` (what :func:`provenance` returns) beside it; the book's status page lists
those versions per notebook. The runs themselves are records
(:mod:`wafer_lib.experiments.records`): the comparison and the book read the saved records,
never another notebook's variables, so any run can be repeated alone with new parameters and
compared with the rest.
"""

from __future__ import annotations

import platform
import subprocess
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["provenance", "PROVENANCE_PACKAGES"]

#: Distributions whose versions :func:`provenance` records, as the running process sees them.
PROVENANCE_PACKAGES = ("numpy", "scipy", "numba", "control", "matplotlib", "wafer_lib")


def provenance() -> dict[str, Any]:
    """Python, platform, package versions and wafer_lib's git commit of this process.

    ``commit`` is ``git rev-parse HEAD`` of the checkout wafer_lib is imported from, with
    ``+dirty`` when what the results depend on (``wafer_lib/``, ``notebooks/``, the environment
    files, the Makefile) differs from that commit, new files included; ``"unknown"`` without
    git.

    >>> sorted(provenance()["packages"]) == sorted(PROVENANCE_PACKAGES)
    True
    """
    packages = {}
    for name in PROVENANCE_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = "not installed"
    return {
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "packages": packages,
        "commit": _commit(),
    }


def _commit() -> str:
    here = str(Path(__file__).resolve().parent)

    def git(*args: str) -> subprocess.CompletedProcess:
        cmd = ["git", "-C", here, *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=10)

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode != 0:
            return "unknown"
        # what the results depend on: the library, the notebooks, the environment
        paths = ("wafer_lib", "notebooks", "pyproject.toml", "environment.txt", "Makefile")
        top = [f":(top){p}" for p in paths]
        dirty = git("status", "--porcelain", "--untracked-files=all", "--", *top).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head.stdout.strip()[:12] + ("+dirty" if dirty else "")
