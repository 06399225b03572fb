"""Typed run results on disk: one schema that the writer and every reader share.

A chapter's run returns a frozen dataclass that derives from :class:`Record`. It is written
with :meth:`Record.save` and read back with :meth:`Record.load` (or, as one JSON text, with
:meth:`Record.to_json` / :meth:`Record.from_json`), so the chapter that writes a run and the
comparison that reads it use the same type, and a reader gets the fields by name, not by
string keys of a hand-made dictionary.

What a field may hold: ``bool``, ``int``, ``float`` (NaN and infinities included, written
explicitly), ``str``, ``None``, NumPy arrays (numeric, bool or str), tuples, lists and dicts
of these, nested :class:`Record` s, and other dataclasses (a method's parameters, say) when
the field's type names the class. ``save`` writes the small values as JSON
(``<name>.json``) and every array of more than :data:`INLINE_LIMIT` elements into
``<name>.npz`` beside it; ``load`` checks that the file holds the type asked for and names
the file and the field in every error (missing file, truncated or corrupt JSON, wrong type,
missing field, and the bare ``NaN`` / ``Infinity`` tokens that :func:`json.loads` would
otherwise accept from a hand-edited or foreign file).

>>> from dataclasses import dataclass
>>> import numpy as np
>>> @dataclass(frozen=True)
... class Demo(Record):
...     name: str
...     cost: np.ndarray
...     best: float = float("nan")
>>> run = Demo("x", np.arange(3.0))
>>> back = Demo.from_json(run.to_json())
>>> back.name, back.cost.tolist(), bool(np.isnan(back.best))
('x', [0.0, 1.0, 2.0], True)
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import tempfile
import typing
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

__all__ = ["INLINE_LIMIT", "Record", "RecordError"]

#: Arrays with more elements than this go to the ``.npz`` file of :meth:`Record.save`.
INLINE_LIMIT = 64
_SCHEMA = 1
R = TypeVar("R", bound="Record")


class RecordError(ValueError):
    """A record file is missing, corrupt, of another type or lacks a field."""


@dataclasses.dataclass(frozen=True)
class Record:
    """Base of a typed, frozen run result that can be saved and loaded (module docstring)."""

    # -- one JSON text ---------------------------------------------------------------------
    def to_json(self) -> str:
        """The whole record as one JSON text (arrays inline)."""
        return json.dumps(_encode(self, arrays=None), indent=1, allow_nan=False)

    @classmethod
    def from_json(cls: type[R], text: str, *, source: str = "JSON text") -> R:
        """The record written by :meth:`to_json` (``source`` names it in errors).

        Raises
        ------
        RecordError
            If ``text`` is not valid JSON, holds a bare ``NaN``, ``Infinity`` or
            ``-Infinity`` (named with its field; a record writes non-finite floats as
            ``{"__float__": "nan"}``), holds another type, or lacks a field.
        """
        try:
            data = json.loads(text, parse_constant=_BareConstant)
        except json.JSONDecodeError as exc:
            raise RecordError(f"{source}: not valid JSON ({exc})") from None
        _refuse_bare_constants(data, source)
        return _decode_record(cls, data, arrays=None, where=source)

    # -- a folder ----------------------------------------------------------------------------
    @classmethod
    def file_name(cls) -> str:
        """The file stem of a saved run: the class name in snake case.

        A capital starts a word, and so does the last capital of a run of capitals followed
        by a lower-case letter: ``IlcRun`` is ``ilc_run``, ``StageARun`` ``stage_a_run``,
        ``FRFRun`` ``frf_run``.
        """
        name = cls.__name__
        name = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1_\2", name)
        return re.sub(r"([a-z0-9])([A-Z])", r"\1_\2", name).lower()

    def save(self, folder: str | os.PathLike, name: str | None = None) -> Path:
        """Write ``<folder>/<name>.json`` (+ ``.npz`` of large arrays) atomically; return its path.

        Each file is written to a temporary file in ``folder`` and renamed, so a reader never
        sees a half-written record and an interrupted save leaves the previous one intact.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        stem = name or self.file_name()
        arrays: dict[str, np.ndarray] = {}
        text = json.dumps(_encode(self, arrays=arrays), indent=1, allow_nan=False)
        npz = folder / f"{stem}.npz"
        if arrays:
            _atomic_write(npz, lambda f: np.savez(f, **arrays))
        elif npz.exists():
            npz.unlink()
        path = folder / f"{stem}.json"
        _atomic_write(path, lambda f: f.write(text.encode()))
        return path

    @classmethod
    def load(cls: type[R], folder: str | os.PathLike, name: str | None = None) -> R:
        """Read the record :meth:`save` wrote into ``folder``.

        The file is ``<folder>/<name>.json`` (``name`` defaults to :meth:`file_name`), written
        by ``save`` of the same class: each chapter saves the record its ``run`` returns into
        its results folder (:func:`wafer_lib.notebook.chapter.save`; ``ilc_run.json`` is the
        :class:`~wafer_lib.experiments.ilc_chapter.IlcRun` of the ILC chapter).

        Raises
        ------
        RecordError
            Naming the file (and the field, where there is one) if the file is missing,
            truncated or corrupt, holds a bare ``NaN``, ``Infinity`` or ``-Infinity`` (which
            no record writes: it stores non-finite floats as ``{"__float__": "nan"}``), holds
            another type or schema, lacks a field of ``cls``, or if its ``.npz`` is corrupt or
            lacks an array.
        """
        stem = name or cls.file_name()
        path = Path(folder) / f"{stem}.json"
        if not path.is_file():
            raise RecordError(f"{path}: no such file (has the run that writes it been made?)")
        try:
            data = json.loads(path.read_text(), parse_constant=_BareConstant)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise RecordError(f"{path}: corrupt or truncated JSON ({exc})") from None
        _refuse_bare_constants(data, str(path))
        npz = path.with_suffix(".npz")
        arrays: dict[str, np.ndarray] = {}
        if npz.exists():
            try:
                with np.load(npz, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
            except Exception as exc:  # zipfile/ValueError/OSError: a corrupt archive
                raise RecordError(f"{npz}: corrupt array file ({exc})") from None
        return _decode_record(cls, data, arrays=arrays, where=str(path))


# ------------------------------------------------------------------------------- encoding
def _encode(value: Any, arrays: dict | None, path: str = "") -> Any:
    if isinstance(value, Record):
        out = {"__type__": type(value).__name__, "__schema__": _SCHEMA}
        for f in dataclasses.fields(value):
            out[f.name] = _encode(getattr(value, f.name), arrays, f"{path}{f.name}.")
        return out
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # a plain (frozen) dataclass, e.g. a method's parameters: its fields, by name
        fields = {}
        for f in dataclasses.fields(value):
            fields[f.name] = _encode(getattr(value, f.name), arrays, f"{path}{f.name}.")
        return {"__dataclass__": type(value).__name__, "fields": fields}
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise RecordError(f"{path[:-1]}: object arrays cannot be stored")
        if arrays is not None and value.size > INLINE_LIMIT:
            key = path[:-1] or "value"
            arrays[key] = value
            return {"__npz__": key}
        kind = "str" if value.dtype.kind == "U" else str(value.dtype)
        return {"__array__": [_encode(v, None) for v in value.ravel().tolist()],
                "dtype": kind, "shape": list(value.shape)}  # fmt: skip
    if isinstance(value, bool | None | str):
        return value
    if isinstance(value, np.generic):
        return _encode(value.item(), arrays, path)
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else {"__float__": repr(value)}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, arrays, f"{path}{i}.") for i, v in enumerate(value)]}
    if isinstance(value, list):
        return [_encode(v, arrays, f"{path}{i}.") for i, v in enumerate(value)]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise RecordError(f"{path[:-1]}: dict keys must be strings")
        return {"__dict__": {k: _encode(v, arrays, f"{path}{k}.") for k, v in value.items()}}
    raise RecordError(f"{path[:-1] or 'value'}: cannot store a {type(value).__name__}")


def _decode(value: Any, hint: Any, arrays: dict | None, where: str) -> Any:
    if isinstance(value, dict):
        if "__type__" in value:
            cls = _record_in(hint) if not isinstance(hint, type) else hint
            if not (isinstance(cls, type) and issubclass(cls, Record)):
                raise RecordError(f"{where}: a nested record where the field is not a Record")
            return _decode_record(cls, value, arrays, where)
        if "__dataclass__" in value:
            cls = _dataclass_in(hint)
            if cls is None or cls.__name__ != value["__dataclass__"]:
                raise RecordError(f"{where}: a stored {value['__dataclass__']} where the field "
                                  f"is typed {hint!r}")  # fmt: skip
            hints = typing.get_type_hints(cls)
            kwargs = {
                k: _decode(v, hints.get(k), arrays, f"{where}.{k}")
                for k, v in value["fields"].items()
            }
            try:
                return cls(**kwargs)
            except (TypeError, ValueError) as exc:
                raise RecordError(
                    f"{where}: {cls.__name__} refused the stored values ({exc})"
                ) from None
        if "__npz__" in value:
            key = value["__npz__"]
            if arrays is None or key not in arrays:
                raise RecordError(f"{where}: array {key!r} missing from the .npz file")
            return arrays[key]
        if "__array__" in value:
            dtype = value["dtype"]
            items = [_decode(v, None, None, where) for v in value["__array__"]]
            arr = np.array(items, dtype=str if dtype == "str" else dtype)
            return arr.reshape(value["shape"])
        if "__float__" in value:
            token = value["__float__"]
            if token not in _NON_FINITE:
                raise RecordError(f"{where}: {{'__float__': {token!r}}} is not one of the "
                                  f"non-finite floats a record writes {_NON_FINITE}")  # fmt: skip
            return float(token)
        if "__tuple__" in value:
            return tuple(_decode(v, _item_hint(hint, i), arrays, where)
                         for i, v in enumerate(value["__tuple__"]))  # fmt: skip
        if "__dict__" in value:
            vh = _value_hint(hint)
            return {k: _decode(v, vh, arrays, where) for k, v in value["__dict__"].items()}
        raise RecordError(f"{where}: unknown value {sorted(value)[:3]}")
    if isinstance(value, list):
        return [_decode(v, _value_hint(hint), arrays, where) for v in value]
    return value


def _decode_record(cls: type[R], data: Any, arrays: dict | None, where: str) -> R:
    if not isinstance(data, dict) or "__type__" not in data:
        raise RecordError(f"{where}: not a saved record")
    if data["__type__"] != cls.__name__:
        raise RecordError(f"{where}: holds a {data['__type__']}, not a {cls.__name__}")
    if data.get("__schema__") != _SCHEMA:
        raise RecordError(f"{where}: schema {data.get('__schema__')!r}, expected {_SCHEMA}")
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise RecordError(
                    f"{where}: field {f.name!r} of {cls.__name__} is missing (the file is "
                    f"older than this {cls.__name__}, or was edited by hand: run again the "
                    f"chapter that saves it)"
                )
            continue
        kwargs[f.name] = _decode(data[f.name], hints.get(f.name), arrays, f"{where}: {f.name}")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise RecordError(f"{where}: {cls.__name__} refused the stored values ({exc})") from None


class _BareConstant:
    """What ``json.loads`` makes of a bare ``NaN``/``Infinity``/``-Infinity`` token here."""

    def __init__(self, token: str) -> None:
        self.token = token


#: The only values of ``{"__float__": ...}``: ``repr`` of the non-finite floats.
_NON_FINITE = ("nan", "inf", "-inf")
#: Keys of the encoding (not fields) that a field path skips.
_WRAPPERS = ("__tuple__", "__dict__", "__array__")


def _refuse_bare_constants(data: Any, where: str) -> None:
    """Raise naming the first bare non-finite token of ``data`` and its field path."""
    found = _first_bare(data, ())
    if found is not None:
        path, token = found
        field = ".".join(path) or "(top level)"
        raise RecordError(
            f"{where}: field {field} holds the bare JSON token {token}, which no record "
            f"writes (a record stores a non-finite float as {{'__float__': 'nan'}}, 'inf' or "
            f"'-inf'): the file was edited by hand or written by another program"
        )


def _first_bare(data: Any, path: tuple[str, ...]) -> tuple[tuple[str, ...], str] | None:
    if isinstance(data, _BareConstant):
        return path, data.token
    if isinstance(data, dict):
        items = data.items()
        is_dataclass = "__dataclass__" in data
        for k, v in items:
            skip = k in _WRAPPERS or (is_dataclass and k == "fields")
            found = _first_bare(v, path if skip else (*path, k))
            if found is not None:
                return found
    elif isinstance(data, list):
        for i, v in enumerate(data):
            found = _first_bare(v, (*path, str(i)))
            if found is not None:
                return found
    return None


def _record_in(hint: Any) -> Any:
    """The Record class inside an Optional/Union hint, else the hint."""
    for arg in typing.get_args(hint):
        if isinstance(arg, type) and issubclass(arg, Record):
            return arg
    return hint


def _dataclass_in(hint: Any) -> Any:
    """The dataclass named by a hint (or inside an Optional/Union hint), else None."""
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return hint
    for arg in typing.get_args(hint):
        if isinstance(arg, type) and dataclasses.is_dataclass(arg):
            return arg
    return None


def _item_hint(hint: Any, i: int) -> Any:
    args = typing.get_args(hint)
    if not args:
        return None
    if len(args) == 2 and args[1] is Ellipsis:
        return _record_in(args[0]) if typing.get_args(args[0]) else args[0]
    return args[i] if i < len(args) else None


def _value_hint(hint: Any) -> Any:
    args = typing.get_args(hint)
    return args[-1] if args else None


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
