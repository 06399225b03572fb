"""``make bench``: run wafer_lib's benchmarks, print the tables, write build/bench.json.

The benchmarks live in :mod:`wafer_lib.experiments.benchmarks` (the book's Performance page
runs them too); ``--quick`` is what CI runs.
"""

from wafer_lib.experiments.benchmarks import main

if __name__ == "__main__":
    raise SystemExit(main())
