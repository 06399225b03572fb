"""Re-run one notebook with new parameters into its own folder (what ``make run`` calls).

The parameters are checked against ``wafer_lib.notebook.parameters`` before a kernel starts: a
misspelt name or a value out of range fails at once, naming the parameter and what it accepts. The
run goes to ``build/runs/<name>/`` (or ``--out``), never to the book's ``build/executed/`` or
``build/results/``. The executed notebook is ``<out>/<name>.ipynb`` and the notebook's results
(the chapter's ``<chapter>_run.json``, ...) land beside it (its ``output_dir`` is the run folder).
The notebook's progress lines and prints stream to this terminal while it runs, with papermill's
cell progress bar when the terminal is interactive.

No run loses a result. Beside the run folder ``<out>``:

- ``<out>.lock`` is held (``fcntl.flock``) for the whole run and names its pid and start time: a
  second run into the same folder fails at once, naming the first; a lock left by a run that no
  longer runs is taken over, with a message;
- the run executes in a new folder ``<out>.partial-<pid>``, which replaces ``<out>`` only when
  papermill succeeded; until then the previous run in ``<out>`` stays as it was;
- a failed or interrupted run (a cell's exception, SIGINT, SIGTERM, a dead kernel) leaves the
  previous run and becomes ``<out>.failed/``: its partial notebook's metadata says why (the
  exception, or the signal) and when it ended;
- only files a run wrote are ever deleted: a run folder's marker ``.wafer-run`` lists them, and a
  folder holding any other file is refused, naming the files (nothing is deleted).

Usage::

    python scripts/run_notebook.py ilc -p iterations 20 -p q_cutoff_hz 400
    python scripts/run_notebook.py stage_a --out /tmp/fast -p scan_velocity 0.25
    python scripts/run_notebook.py ilc --list        # the parameters and their ranges

``-p NAME VALUE`` converts VALUE as papermill's ``-p`` does (True/False/None, int, float, else
a string); ``-r NAME VALUE`` passes VALUE as a string. A ``results_dir`` (the comparison's) is
taken relative to the current folder, and defaults to the book's ``build/results``.

Run without arguments, the script reads ``make run``'s variables from the environment, verbatim
(:func:`command_from_environment`): ``WAFER_RUN_NB``, ``WAFER_RUN_OUT``, and ``WAFER_RUN_ARGS`` and
``WAFER_RUN_PARAMS``, which it splits as a shell would (``shlex``) but without expanding or
running anything.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import shlex
import shutil
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import nbformat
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
BOOK_SUBFOLDERS = ("executed", "results", "src", "book", "params", "partial", "nbval")
#: A run folder's marker: JSON naming the notebook, the run's status and every file it wrote.
MARKER = ".wafer-run"
USAGE = 'usage: make run NB=<name> ARGS="-p <param> <value> ..." [OUT=<dir>]'


class RunError(Exception):
    """Why a run cannot start or finish; printed as ``error: ...`` and exit status 2."""


# --- run folders ---------------------------------------------------------------------------------
def unsafe_run_folder(out: Path) -> str:
    """Why ``out`` may not be (re)created as a run folder, or "" if it may.

    A run replaces its folder, so the folder must not be or contain the book's runs, the
    repository, the home folder or the file system root, and an existing folder must hold no file
    that a run did not write (:func:`foreign_files`).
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
    if out.exists() and not out.is_dir():
        return "it is a file"
    foreign = foreign_files(out)
    if foreign:
        shown = ", ".join(foreign[:10]) + (f" and {len(foreign) - 10} more" if foreign[10:] else "")
        return (
            f"it holds files no run wrote ({shown}); nothing was deleted: move them away or "
            "choose another folder"
        )
    return ""


def files_in(folder: Path) -> list[str]:
    """Every file below ``folder`` (symbolic links included), as sorted relative POSIX paths."""
    return sorted(
        p.relative_to(folder).as_posix()
        for p in folder.rglob("*")
        if p.is_symlink() or not p.is_dir()
    )


def _own(name: str, listed: set[str] | None) -> bool:
    """Whether the file ``name`` of a run folder is the run's: listed in its marker or, for a
    folder of an older run_notebook.py (its marker lists nothing), one of the files a run writes.
    """
    if listed is not None:
        return name in listed
    top = "/" not in name
    return name in (MARKER, "provenance.json") or (
        top and name.endswith((".ipynb", "_run.json", "_run.npz"))
    )


def foreign_files(folder: Path) -> list[str]:
    """The files of ``folder`` that no run wrote (all of them in a folder without a marker)."""
    if not folder.is_dir():
        return []
    names = files_in(folder)
    try:
        listed = set(json.loads((folder / MARKER).read_text())["files"])
    except FileNotFoundError:
        return names
    except (ValueError, KeyError, TypeError):
        listed = None  # an older marker: one line of text, no list
    return [name for name in names if not _own(name, listed)]


def write_marker(folder: Path, notebook: str, status: str, **more: str) -> None:
    """Mark ``folder`` as a run's (``status``: running, complete, failed), listing its files."""
    files = sorted({*files_in(folder), MARKER})
    text = {"notebook": notebook, "by": "scripts/run_notebook.py", "status": status, **more}
    (folder / MARKER).write_text(json.dumps({**text, "files": files}, indent=1) + "\n")


def remove_run_folder(folder: Path) -> None:
    """Delete a run folder, which must hold only files a run wrote (else :class:`RunError`)."""
    if not folder.exists():
        return
    problem = unsafe_run_folder(folder)
    if problem:
        raise RunError(f"{folder} was not removed: {problem}")
    shutil.rmtree(folder)


# --- the lock ------------------------------------------------------------------------------------
class FolderLock:
    """An exclusive lock on one run folder: the file ``<out>.lock``, held with ``fcntl.flock``.

    The lock file names its holder (pid, notebook, start time), so that a second run can say who
    holds it. The operating system drops a flock when its process ends, however it ends: a lock
    file whose flock nobody holds is a killed run's, and is taken over with a message naming it.
    """

    def __init__(self, out: Path, notebook: str):
        self.out, self.path, self.notebook = out, out.with_name(out.name + ".lock"), notebook
        self.fd = -1
        self.stale: dict | None = None  #: the holder a stale lock named, once taken over

    def __enter__(self) -> FolderLock:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._holder(fd, wait=True)
                os.close(fd)
                raise RunError(
                    f"{self.out} is in use by another run ({describe_holder(holder)}; lock "
                    f"{self.path}): wait for it to end, or choose another OUT"
                ) from None
            try:  # the file may have been unlinked by its holder between open and flock
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        self.fd = fd
        self.stale = self._holder(fd) or None
        if self.stale:
            print(
                f"note: taking over the stale lock {self.path}: its run "
                f"({describe_holder(self.stale)}) is no longer running",
                file=sys.stderr,
            )
        me = {"pid": os.getpid(), "notebook": self.notebook, "started": now()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode(), 0)
        return self

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)  # while still held: no one takes an unlinked file
        os.close(self.fd)

    @staticmethod
    def _holder(fd: int, wait: bool = False) -> dict:
        """The holder a lock file names ({} if empty: then, if ``wait``, retry for 1 s, since a
        holder writes its name just after it took the lock)."""
        for _ in range(20 if wait else 1):
            text = os.pread(fd, 4096, 0).decode(errors="replace")
            if text:
                try:
                    return json.loads(text)
                except ValueError:
                    return {"text": text.strip()}
            time.sleep(0.05)
        return {}


def describe_holder(holder: dict) -> str:
    """``pid 123, notebook ilc, started 2025-01-01T12:00:00+00:00`` (what a lock file says)."""
    if "pid" not in holder:
        return holder.get("text", "pid unknown")
    return (
        f"pid {holder['pid']}, notebook {holder.get('notebook')}, started {holder.get('started')}"
    )


# --- signals -------------------------------------------------------------------------------------
class Signals:
    """SIGINT and SIGTERM stop the run alike: the first one raises ``KeyboardInterrupt`` (so
    papermill stops and shuts its kernel down), later ones are only recorded, and none is acted on
    once ``finishing`` is set, while the run's folders are being renamed into place."""

    def __init__(self) -> None:
        self.received: str | None = None
        self.finishing = False

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame) -> None:
        first = self.received is None
        self.received = self.received or signal.Signals(signum).name
        if first and not self.finishing:
            raise KeyboardInterrupt(self.received)

    def exit_status(self) -> int:
        return 128 + signal.Signals[self.received or "SIGINT"].value


def now() -> str:
    return datetime.now(UTC).isoformat()


def mark_failed(folder: Path, notebook: str, reason: str, interrupted: bool) -> None:
    """Record in a failed attempt's executed notebook why it failed and when it ended.

    Papermill records a cell's exception itself, but not an interrupt: then it leaves no
    exception, and marks the interrupted and the never-run cells completed. Here the notebook's
    ``metadata.papermill`` gets ``exception`` and ``end_time``, ``metadata.wafer_run`` the reason,
    and an interrupt's never-started cells are pending again, the last started one failed.
    """
    path = folder / f"{notebook}.ipynb"
    if path.is_file():
        try:
            nb = nbformat.read(path, as_version=4)
        except Exception:  # a notebook cut off mid-write: leave it as it is
            nb = None
        if nb is not None:
            end = now()
            pm = nb.metadata.setdefault("papermill", {})
            pm["exception"] = True
            pm["end_time"] = pm.get("end_time") or end
            nb.metadata["wafer_run"] = {"status": "failed", "reason": reason, "end_time": end}
            if interrupted:
                started = [c for c in nb.cells if c.metadata.get("papermill", {}).get("start_time")]
                for cell in nb.cells:
                    if cell.metadata.get("papermill", {}).get("start_time") is None:
                        cell.metadata.setdefault("papermill", {})["status"] = "pending"
                if started:
                    started[-1].metadata.papermill["status"] = "failed"
            nbformat.write(nb, path)
    write_marker(folder, notebook, "failed", reason=reason, end_time=now())


def keep_failed(partial: Path, failed: Path, notebook: str, reason: str, interrupted: bool) -> str:
    """Turn the attempt ``partial`` into ``failed`` (replacing an earlier failed attempt);
    return where it is now, for the message."""
    mark_failed(partial, notebook, reason, interrupted)
    try:
        remove_run_folder(failed)
    except RunError as exc:
        print(f"note: {exc}", file=sys.stderr)
        return str(partial)
    os.rename(partial, failed)
    return str(failed)


# --- the command line ----------------------------------------------------------------------------
def command_from_environment(environ: dict[str, str]) -> tuple[str, list[str]]:
    """The notebook and the other arguments of a ``make run``, from the variables the Makefile
    exports verbatim.

    ``WAFER_RUN_NB`` is the notebook and ``WAFER_RUN_OUT`` the folder, each taken whole (spaces,
    quotes and ``$`` are part of the name); ``WAFER_RUN_ARGS`` and ``WAFER_RUN_PARAMS`` are split
    into words as a shell would (``shlex.split``: quotes group, nothing is expanded or run).

    >>> command_from_environment({"WAFER_RUN_NB": "ilc", "WAFER_RUN_ARGS": "-r x 'a b'"})
    ('ilc', ['-r', 'x', 'a b'])
    >>> command_from_environment({"WAFER_RUN_NB": "ilc", "WAFER_RUN_OUT": "/tmp/my run"})
    ('ilc', ['--out=/tmp/my run'])
    """
    notebook = environ.get("WAFER_RUN_NB", "")
    if not notebook:
        raise RunError(f"no notebook (NB=)\n{USAGE}\nnotebooks: {' '.join(NOTEBOOK_PARAMETERS)}")
    argv: list[str] = []
    for var in ("ARGS", "PARAMS"):
        text = environ.get(f"WAFER_RUN_{var}", "")
        try:
            argv += shlex.split(text)
        except ValueError as exc:
            raise RunError(f"{var}={text!r} cannot be split into arguments: {exc}") from None
    if environ.get("WAFER_RUN_OUT"):
        argv.append("--out=" + environ["WAFER_RUN_OUT"])
    return notebook, argv


def parse(argv: list[str], notebook: str | None = None) -> argparse.Namespace:
    """The command line; with ``notebook`` (``make run``'s NB), ``argv`` holds only options, so
    that a stray word of ARGS is refused by name rather than taken for the notebook."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    if notebook is None:
        parser.add_argument("notebook", help="notebook name, a file notebooks/<name>.ipynb")
    else:
        parser.set_defaults(notebook=notebook)
    parser.add_argument("--out", type=Path, help="run folder (default build/runs/<name>)")
    parser.add_argument("--list", action="store_true", help="list the parameters and stop")
    parser.add_argument(
        "--notebooks",
        type=Path,
        default=ROOT / "notebooks",
        help="folder of the source notebooks (default notebooks/; the tests use their own)",
    )
    parser.add_argument(
        "-p", "--parameters", nargs=2, action="append", default=[], metavar=("NAME", "VALUE")
    )
    parser.add_argument(
        "-r", "--parameters-raw", nargs=2, action="append", default=[], metavar=("NAME", "VALUE")
    )
    return parser.parse_args(argv)


def checked_values(args: argparse.Namespace, out: Path) -> dict:
    """The run's parameter values, checked (:class:`ParameterError`, :class:`RunError`)."""
    values = {name: _resolve_type(value) for name, value in args.parameters}
    values.update(dict(args.parameters_raw))
    if "output_dir" in values:
        raise ParameterError("output_dir is the run folder: use --out (make run OUT=...)")
    values = check_values(args.notebook, values)
    if "results_dir" in {p.name for p in NOTEBOOK_PARAMETERS[args.notebook]}:
        # Relative to where the command was typed (not to the run folder the kernel runs in);
        # by default the book's own results, so a re-run compares with the book's method runs.
        given = Path(values.get("results_dir", ROOT / "build" / "results"))
        inside = (given if given.is_absolute() else Path.cwd() / given).resolve()
        values["results_dir"] = str(inside)
        if inside == out or out in inside.parents:
            raise RunError(
                f"results_dir {inside} is inside the run folder {out}, which the run "
                "replaces; choose another --out"
            )
    return values


def main(argv: list[str] | None = None) -> int:
    """Check, lock, run into ``<out>.partial-<pid>``, then swap in or keep as ``<out>.failed``."""
    argv = sys.argv[1:] if argv is None else argv
    signals = Signals()
    try:
        notebook = None
        if not argv and "WAFER_RUN_NB" in os.environ:  # make run
            notebook, argv = command_from_environment(os.environ)
        args = parse(argv, notebook)
        if args.list:
            print(describe(args.notebook))
            return 0
        out = args.out.expanduser() if args.out else ROOT / "build" / "runs" / args.notebook
        out = out.resolve()
        values = checked_values(args, out)
        source = args.notebooks / f"{args.notebook}.ipynb"
        if not source.is_file():  # check_values knows every notebook; this guards a missing file
            raise RunError(f"no notebook {source}")
        failed = out.with_name(out.name + ".failed")
        for folder, what in ((out, "--out"), (failed, "its failed-run folder")):
            problem = unsafe_run_folder(folder)
            if problem:
                raise RunError(f"{what} {folder}: {problem}")
        signals.install()
        out.parent.mkdir(parents=True, exist_ok=True)
        with FolderLock(out, args.notebook) as lock:
            return run(args.notebook, source, values, out, failed, lock, signals)
    except (ParameterError, RunError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the run started
        print(f"\ninterrupted ({signals.received or 'SIGINT'}); nothing changed", file=sys.stderr)
        return signals.exit_status()


def run(
    notebook: str,
    source: Path,
    values: dict,
    out: Path,
    failed: Path,
    lock: FolderLock,
    signals: Signals,
) -> int:
    """Execute ``source`` into a new folder beside ``out``; swap it in only if it succeeded."""
    for folder in (out, failed):  # again, under the lock: what another run may have left
        problem = unsafe_run_folder(folder)
        if problem:
            raise RunError(f"{folder}: {problem}")
    if lock.stale:  # a killed run's unfinished folder: kept as the failed attempt it was
        dead = out.with_name(f"{out.name}.partial-{lock.stale.get('pid')}")
        if dead.is_dir() and not foreign_files(dead):
            reason = f"killed: its run ({describe_holder(lock.stale)}) ended without finishing"
            where = keep_failed(dead, failed, lock.stale.get("notebook", notebook), reason, True)
            print(f"note: its unfinished folder is now {where}", file=sys.stderr)
    partial = out.with_name(f"{out.name}.partial-{os.getpid()}")
    try:
        partial.mkdir()
    except FileExistsError:
        raise RunError(
            f"{partial} exists: remove it (an earlier run's unfinished folder)"
        ) from None
    shown = source.relative_to(ROOT) if ROOT in source.parents else source
    os.environ.setdefault("WAFER_PROGRESS", "1")
    os.environ["WAFER_BOOK_RUN"] = "0"  # a re-run is never one of the book's runs
    interrupted = False
    try:  # from its folder's creation on, an interrupt leaves a marked failed attempt
        write_marker(partial, notebook, "running")
        print(f"run: {shown} -> {out / source.name} (running in {partial})", file=sys.stderr)
        for name, value in values.items():
            print(f"  {name} = {value!r}", file=sys.stderr)
        papermill.execute_notebook(
            str(source),
            str(partial / source.name),
            parameters={**values, "output_dir": "."},
            cwd=str(partial),
            kernel_name="python3",
            progress_bar=sys.stderr.isatty(),
            stdout_file=sys.stdout,
            stderr_file=sys.stderr,
        )
        signals.finishing = True
        reason = ""
    except papermill.PapermillExecutionError as exc:
        reason = f"failed in cell {exc.exec_count}: {exc.ename}: {exc.evalue}"
    except KeyboardInterrupt:
        reason, interrupted = f"interrupted by {signals.received or 'SIGINT'}", True
    except Exception as exc:  # a dead kernel, a papermill error, ...
        reason = f"failed: {type(exc).__name__}: {exc}"
    signals.finishing = True  # from here on the folders are renamed: signals wait
    previous = (
        f"the previous run in {out} is untouched" if out.exists() else f"{out} was not created"
    )
    if reason:
        where = keep_failed(partial, failed, notebook, reason, interrupted)
        print(
            f"\nerror: {notebook} {reason}\n{previous}; the failed attempt (its partial notebook "
            f"says why) is {where}/",
            file=sys.stderr,
        )
        return signals.exit_status() if interrupted else 1
    write_marker(partial, notebook, "complete")
    problem = unsafe_run_folder(out)  # a file someone put into <out> while this run ran
    if problem:
        raise RunError(f"the run is complete in {partial} but not moved to {out}: {problem}")
    old = out.with_name(f"{out.name}.old-{os.getpid()}")
    if out.exists():
        os.rename(out, old)
    os.rename(partial, out)
    shutil.rmtree(old, ignore_errors=True)
    if failed.exists() and not foreign_files(failed):
        shutil.rmtree(failed)  # an earlier attempt, now superseded
    print(f"run: {out / source.name}; results (<chapter>_run.json, ...) in {out}/", file=sys.stderr)
    if signals.received:
        print(
            f"note: {signals.received} arrived while finishing; the run is complete",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
