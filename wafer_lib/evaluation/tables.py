"""Tables as pandas data frames, and the one helper that renders them for the book.

Every table of the book is a :class:`pandas.DataFrame` built by the library (the unit in the
column header, :func:`header`; the paper's values in columns of their own) and turned into
text by :func:`markdown`, with one format per column. The notebooks display that text
(:func:`wafer_lib.notebook.chapter.show`), so no table is assembled from strings in a cell.

>>> import pandas as pd
>>> df = pd.DataFrame({"law": ["P-type", "norm-optimal"], header("rho", None): [0.99, 0.5],
...                    header("error", "m"): [1.5e-7, 2.25e-9]})
>>> print(markdown(df, {header("rho", None): "{:.3f}", header("error", "m"): "{:.2e}"}))
| law          | rho   | error (m)   |
|:-------------|:------|:------------|
| P-type       | 0.990 | 1.50e-07    |
| norm-optimal | 0.500 | 2.25e-09    |
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import pandas as pd

__all__ = ["header", "formatted", "markdown", "MINUS"]

#: The typographic minus the book prints in numbers (so "-1e-07" never breaks at the dash).
MINUS = "\u2212"

Format = str | Callable[[object], str]


def header(name: str, unit: str | None) -> str:
    """A column header with its unit: ``"error (m)"``; ``name`` alone if ``unit`` is None."""
    if not name:
        raise ValueError("a column needs a name")
    return name if unit is None else f"{name} ({unit})"


def formatted(
    df: pd.DataFrame, formats: Mapping[str, Format] | None = None, *, na: str = "-"
) -> pd.DataFrame:
    """A copy of ``df`` with every cell as text.

    ``formats`` maps a column to a format string (``"{:.3e}"``) or a function; other columns
    use ``str``. Missing values (None, NaN) print as ``na``; a format naming no column raises.
    """
    formats = dict(formats or {})
    unknown = [c for c in formats if c not in df.columns]
    if unknown:
        raise KeyError(f"formats name columns the table lacks: {unknown}; it has {list(df)}")
    out = {}
    for col in df.columns:
        fmt = formats.get(col, str)
        out[col] = [_cell(v, fmt, na) for v in df[col].tolist()]
    return pd.DataFrame(out, index=df.index, columns=df.columns)


def markdown(
    df: pd.DataFrame, formats: Mapping[str, Format] | None = None, *, index: bool = False
) -> str:
    """The table as a Markdown (pipe) table, every cell formatted by ``formats``."""
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"df must be a pandas DataFrame, got {type(df).__name__}")
    if df.columns.duplicated().any():
        raise ValueError(f"duplicate column names: {list(df.columns)}")
    text = formatted(df, formats)
    return text.to_markdown(index=index, disable_numparse=True)


def _cell(value: object, fmt: Format, na: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return na
    if isinstance(fmt, str):
        return fmt.format(value)
    return fmt(value)
