"""``make bench``, part 2: wall time of ``make book`` from clean and with nothing changed.

Runs ``make clean`` (build products only; ``.venv`` stays), then ``make book`` twice, and
merges ``book_clean_s`` and ``book_noop_s`` into the benchmark JSON file.
"""

import argparse
import json
import subprocess
import time
from pathlib import Path


def _timed(*cmd: str) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", type=Path, required=True, help="benchmark JSON to update")
    args = ap.parse_args(argv)
    subprocess.run(["make", "clean"], check=True, stdout=subprocess.DEVNULL)
    clean = _timed("make", "book")
    noop = _timed("make", "book")
    data = json.loads(args.output.read_text()) if args.output.exists() else {}
    data.update(book_clean_s=clean, book_noop_s=noop)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(data, indent=2) + "\n")
    print(f"make book from clean: {clean:.1f} s; with nothing changed: {noop:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
