"""Re-run one notebook with new parameters into its own folder (what ``make run`` calls).

The parameters are checked against ``wafer_lib.notebook.parameters`` before a kernel starts: a
misspelt name or a value out of range fails at once, naming the parameter and what it accepts. The
run goes to ``build/runs/<name>/`` (or ``--out``), never to the book's ``build/executed/`` or
``build/results/``; an existing folder is replaced only if an earlier run made it (it holds
``.wafer-run``) or it is empty. The executed notebook is ``<out>/<name>.ipynb`` and the notebook's
results (the chapter's ``<chapter>_run.json``, ...) land beside it (its ``output_dir`` is the run
folder). The notebook's progress lines and prints stream to this terminal while it runs, with
papermill's cell progress bar when the terminal is interactive.

Usage::

    python scripts/run_notebook.py ilc -p iterations 20 -p q_cutoff_hz 400
    python scripts/run_notebook.py stage_a --out /tmp/fast -p scan_velocity 0.25
    python scripts/run_notebook.py ilc --list        # the parameters and their ranges

``-p NAME VALUE`` converts VALUE as papermill's ``-p`` does (True/False/None, int, float, else
a string); ``-r NAME VALUE`` passes VALUE as a string. A ``results_dir`` (the comparison's) is
taken relative to the current folder, and defaults to the book's ``build/results``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

import papermill
from papermill.cli import _resolve_type

from wafer_lib.notebook.parameters import (
    NOTEBOOK_PARAMETERS,
    ParameterError,
    check_values,
    describe,
)

ROOT = Path(__file__).resolve().parent.parent
#: Folders that belong to the book's own runs (``make book``): a re-run never writes there.
BOOK_SUBFOLDERS = ("executed", "results", "src", "book", "params")
#: File that marks a folder as a run folder: only such a folder (or an empty one) is replaced.
MARKER = ".wafer-run"


def unsafe_run_folder(out: Path) -> str:
    """Why ``out`` may not be (re)created as a run folder, or "" if it may.

    A run replaces its folder, so the folder must not be or contain the book's runs, the
    repository, the home folder or the file system root, and an existing folder must be empty
    or marked by an earlier run (``MARKER``).
    """
    out = out.resolve()
    build = (ROOT / "build").resolve()  # build/ may be a symbolic link
    protected = (ROOT, build, build / "runs", Path.home().resolve())
    if out == Path(out.anchor) or out in protected or out in ROOT.parents:
        return "that folder is protected"
    for d in (build / b for b in BOOK_SUBFOLDERS):
        if out == d or d in out.parents or out in d.parents:
            return "it holds or is part of the book's runs (build/executed, build/results, ...)"
    if ROOT in out.parents and build not in out.parents:
        return "inside the repository a run folder must be under build/"
    if out.exists():
        if not out.is_dir():
            return "it is a file"
        if any(out.iterdir()) and not (out / MARKER).is_file():
            return (
                f"it exists, is not empty and is not an earlier run's folder (no {MARKER}); "
                "remove it yourself"
            )
    return ""


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("notebook", help="notebook name, a file notebooks/<name>.ipynb")
    parser.add_argument("--out", type=Path, help="run folder (default build/runs/<name>)")
    parser.add_argument("--list", action="store_true", help="list the parameters and stop")
    parser.add_argument(
        "-p", "--parameters", nargs=2, action="append", default=[], metavar=("NAME", "VALUE")
    )
    parser.add_argument(
        "-r", "--parameters-raw", nargs=2, action="append", default=[], metavar=("NAME", "VALUE")
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse(sys.argv[1:] if argv is None else argv)
    source = ROOT / "notebooks" / f"{args.notebook}.ipynb"
    try:
        if args.list:
            print(describe(args.notebook))
            return 0
        values = {name: _resolve_type(value) for name, value in args.parameters}
        values.update(dict(args.parameters_raw))
        if "output_dir" in values:
            raise ParameterError("output_dir is the run folder: use --out (make run OUT=...)")
        values = check_values(args.notebook, values)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not source.is_file():  # check_values knows every notebook; this guards a missing file
        print(f"error: no {source.relative_to(ROOT)}", file=sys.stderr)
        return 2
    out = (args.out or ROOT / "build" / "runs" / args.notebook).resolve()
    if "results_dir" in {p.name for p in NOTEBOOK_PARAMETERS[args.notebook]}:
        # Relative to where the command was typed (not to the run folder the kernel runs in);
        # by default the book's own results, so a re-run compares with the book's method runs.
        given = Path(values.get("results_dir", ROOT / "build" / "results"))
        values["results_dir"] = str(
            (given if given.is_absolute() else Path.cwd() / given).resolve()
        )
        inside = Path(values["results_dir"])
        if inside == out or out in inside.parents:
            print(f"error: results_dir {inside} is inside the run folder {out}, which the run "
                  "replaces; choose another --out", file=sys.stderr)  # fmt: skip
            return 2
    problem = unsafe_run_folder(out)
    if problem:
        print(f"error: --out {out}: {problem}; choose another folder", file=sys.stderr)
        return 2
    if out.exists():
        shutil.rmtree(out)  # a previous run's folder (unsafe_run_folder checked its marker)
    out.mkdir(parents=True)
    (out / MARKER).write_text(f"a run of notebooks/{args.notebook}.ipynb by run_notebook.py\n")
    executed = out / source.name
    print(f"run: {source.relative_to(ROOT)} -> {executed}", file=sys.stderr)
    for name, value in values.items():
        print(f"  {name} = {value!r}", file=sys.stderr)
    os.environ.setdefault("WAFER_PROGRESS", "1")
    os.environ["WAFER_BOOK_RUN"] = "0"  # a re-run is never one of the book's runs
    try:
        papermill.execute_notebook(
            str(source),
            str(executed),
            parameters={**values, "output_dir": "."},
            cwd=str(out),
            kernel_name="python3",
            progress_bar=sys.stderr.isatty(),
            stdout_file=sys.stdout,
            stderr_file=sys.stderr,
        )
    except papermill.PapermillExecutionError as exc:
        print(
            f"\nerror: {args.notebook} failed in cell {exc.exec_count}: {exc.ename}: "
            f"{exc.evalue}\nthe partial notebook is {executed}",
            file=sys.stderr,
        )
        return 1
    print(f"run: {executed}; results (<chapter>_run.json, ...) in {out}/", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
