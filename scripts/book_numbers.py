"""List every number a build of the book shows: glued values and text outputs, per notebook.

``python scripts/book_numbers.py DIR`` prints, for each executed notebook in ``DIR``, the
text of every ``glue`` (its ``text/plain`` form; a figure as ``<figure HASH>``, the start of
the sha1 of its PNG, so a figure that changes by one pixel shows) and of every
Markdown/plain-text output. ``--compare OLD NEW`` lists what differs between two builds
(keys present in one only, or with different text), so a refactoring can show that the
science did not change (exit status 1 if anything differs). Timings differ between runs:
``--ignore PATTERN`` (a regular expression on ``notebook::key``) leaves such keys out.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from pathlib import Path


def numbers(folder: Path) -> dict[str, str]:
    """Return ``{"notebook::key": text}`` for the glued values of every notebook in folder."""
    out: dict[str, str] = {}
    for path in sorted(folder.glob("*.ipynb")):
        nb = json.loads(path.read_text())
        name = path.stem
        n_out = 0
        for cell in nb["cells"]:
            for o in cell.get("outputs", []):
                data = o.get("data", {})
                scrap = o.get("metadata", {}).get("scrapbook", {})
                key = scrap.get("name")
                if key is not None:
                    # myst-nb stores a glued value under its mime prefix, e.g.
                    # application/papermill.record/text/plain
                    prefix = scrap.get("mime_prefix", "")
                    glued = {k[len(prefix) :]: v for k, v in data.items() if k.startswith(prefix)}
                    if "image/png" in glued:
                        png = "".join(glued["image/png"]).encode()
                        text = f"<figure {hashlib.sha1(png).hexdigest()[:12]}>"
                    else:
                        text = "".join(glued.get("text/plain", ""))
                    if not text:
                        raise ValueError(f"{path}: glued value {key!r} has no text/plain form")
                    out[f"{name}::{key}"] = text
                    continue
                if o.get("output_type") == "stream" and o.get("name") == "stdout":
                    text = "".join(o.get("text", ""))
                elif "text/markdown" in data:
                    text = "".join(data["text/markdown"])
                elif "text/html" in data and "image/png" not in data:
                    text = "".join(data["text/html"])
                else:
                    continue
                n_out += 1
                out[f"{name}::output{n_out}"] = text
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path, help="folder(s) of executed notebooks")
    ap.add_argument("--compare", action="store_true", help="compare two folders")
    ap.add_argument("--ignore", default=None, help="regular expression of keys to leave out")
    ap.add_argument("--outputs", action="store_true", help="also compare plain text outputs")
    a = ap.parse_args(argv)
    skip = re.compile(a.ignore) if a.ignore else None

    def keep(k: str) -> bool:
        if skip is not None and skip.search(k):
            return False
        return a.outputs or "::output" not in k

    if not a.compare:
        for folder in a.folders:
            for k, v in numbers(folder).items():
                if keep(k):
                    print(f"{k}\t{v}")
        return 0
    if len(a.folders) != 2:
        ap.error("--compare takes two folders")
    old, new = (numbers(f) for f in a.folders)
    bad = 0
    for k in sorted(set(old) | set(new)):
        if not keep(k):
            continue
        if k not in new:
            print(f"only in {a.folders[0]}: {k} = {old[k]}")
            bad += 1
        elif k not in old:
            print(f"only in {a.folders[1]}: {k} = {new[k]}")
            bad += 1
        elif old[k] != new[k]:
            print(f"differs: {k}: {old[k]!r} -> {new[k]!r}")
            bad += 1
    n = sum(1 for k in set(old) | set(new) if keep(k))
    print(f"{bad} of {n} values differ", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
