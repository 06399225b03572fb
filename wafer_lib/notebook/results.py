"""Results as data: every notebook run writes ``metrics.json`` and its signals as ``.npz``.

The comparison notebooks and the book read these files, never another notebook's variables,
so any run can be repeated alone with new parameters and compared with the rest.
"""

from __future__ import annotations

import json
import math
import platform
import subprocess
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "write_metrics",
    "read_metrics",
    "write_signals",
    "read_signals",
    "provenance",
    "PROVENANCE_PACKAGES",
]

#: Distributions whose versions :func:`provenance` records, as the running process sees them.
PROVENANCE_PACKAGES = ("numpy", "scipy", "numba", "control", "matplotlib", "wafer_lib")


def write_metrics(output_dir: str | Path, metrics: Mapping[str, Any]) -> Path:
    """Write ``metrics`` as ``output_dir/metrics.json`` and return the path.

    Beside it goes ``provenance.json``: what :func:`provenance` returns, the Python and package
    versions of the process that computed the metrics (the book's status page lists them).

    Values must be JSON numbers (finite), strings, booleans, None, or lists/dicts of those;
    numpy scalars and arrays are converted. A non-finite number raises ValueError naming its
    key, so a diverged run cannot write ``NaN`` silently (JSON has no NaN).

    Examples
    --------
    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> p = write_metrics(d, {"peak_error_scan": np.float64(1.5e-7), "iterations": 3})
    >>> read_metrics(d)["peak_error_scan"]
    1.5e-07
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    clean = {str(k): _jsonable(str(k), v) for k, v in metrics.items()}
    path = out / "metrics.json"
    path.write_text(json.dumps(clean, indent=2, sort_keys=True) + "\n")
    (out / "provenance.json").write_text(json.dumps(provenance(), indent=2) + "\n")
    return path


def read_metrics(output_dir: str | Path) -> dict[str, Any]:
    """Read ``output_dir/metrics.json``."""
    return json.loads((Path(output_dir) / "metrics.json").read_text())


def write_signals(output_dir: str | Path, name: str, signals: Mapping[str, Any]) -> Path:
    """Write arrays as ``output_dir/<name>.npz`` (uncompressed) and return the path."""
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.npz"
    np.savez(path, **{k: np.asarray(v) for k, v in signals.items()})
    return path


def read_signals(output_dir: str | Path, name: str) -> dict[str, np.ndarray]:
    """Read ``output_dir/<name>.npz`` into a dict of arrays."""
    with np.load(Path(output_dir) / f"{name}.npz") as data:
        return {k: data[k] for k in data.files}


def _jsonable(key: str, value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_jsonable(key, v) for v in value.tolist()]
    if isinstance(value, (np.generic,)):
        value = value.item()
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"metric {key!r} is not finite: {value!r}")
        return value
    if isinstance(value, Mapping):
        return {str(k): _jsonable(f"{key}.{k}", v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(key, v) for v in value]
    raise ValueError(f"metric {key!r} has a type JSON cannot hold: {type(value).__name__}")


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
