"""Wall time of benchmarks/robustness.py run locally (threads) and with ``--ray`` on 1 and 2
Ray workers, side by side in one run, and whether their tables are the same.

    python benchmarks/ray_wall_times.py [--workers 1 2] [--out DIR] -- ROBUSTNESS ARGUMENTS...

e.g. ``-- --sequences ../shared/data/tracking --names Girl Crossing --methods color --opencv
CSRT --protocols OPE SRE``. Each run is a fresh process (``robustness.py ... --json``; the Ray
runs with an empty ``--ray-out`` each, so every task is tracked); its wall time includes the
imports, the compiles and, for Ray, starting the local Ray and its actors. Prints one row per
run with its wall time and its ratio to the local run's, and says whether each run's
``results`` (every per-sequence metric and mean of the tables) equal the local run's.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROBUSTNESS = Path(__file__).resolve().parent / "robustness.py"


def timed_run(extra, json_path) -> float:
    """Wall seconds of one robustness.py process; its --json written to ``json_path``."""
    start = time.perf_counter()
    subprocess.run([sys.executable, str(ROBUSTNESS), *extra, "--json", str(json_path)],
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--out", help="folder for the runs' JSON files (default: a temporary)")
    parser.add_argument("robustness", nargs=argparse.REMAINDER,
                        help="-- then robustness.py's arguments")
    args = parser.parse_args(argv)
    extra = [a for a in args.robustness if a != "--"]
    out = Path(args.out or tempfile.mkdtemp(prefix="ray-wall-times-"))
    out.mkdir(parents=True, exist_ok=True)
    rows = [("local (threads)", timed_run(extra, out / "local.json"), out / "local.json")]
    for n in args.workers:
        path = out / f"ray{n}.json"
        tasks = Path(tempfile.mkdtemp(prefix=f"ray{n}-tasks-", dir=out))
        seconds = timed_run([*extra, "--ray", "--ray-workers", str(n), "--ray-out", str(tasks)],
                            path)
        rows.append((f"--ray --ray-workers {n}", seconds, path))
    local = json.loads(rows[0][2].read_text())["results"]
    print(f"robustness.py {' '.join(extra)}")
    print(f"{'run':<24}{'wall s':>9}{'/ local':>9}  tables")
    for name, seconds, path in rows:
        same = json.loads(path.read_text())["results"] == local
        print(f"{name:<24}{seconds:>9.0f}{seconds / rows[0][1]:>9.2f}  "
              f"{'the same' if same else 'DIFFERENT'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
