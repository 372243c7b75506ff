"""Every XLA compile of a test-suite run, by program, process and test file.

    python benchmarks/suite_compiles.py --log DIR            # run `pytest` (its addopts) logging
    python benchmarks/suite_compiles.py --log DIR -- tests/trackers -n0   # other pytest arguments
    python benchmarks/suite_compiles.py --report DIR         # the report of an earlier run

The run's processes (pytest's workers, the notebooks' kernels, the command lines the tests
start) all log through ``benchmarks/compile_census/sitecustomize.py`` on ``PYTHONPATH``: one
line per compile with jax's persistent-cache key of the program. The report: how many compiles
and how many seconds in all; the programs compiled again with the same key (in another process,
or in the same one after jax's in-memory cache missed), and what those repeats cost (a repeat
loaded from the suite's persistent compilation cache takes a fraction of its first compile);
the modules and test files that compile longest. Seconds are wall seconds of each compile in
its process: compiles that overlap on two cores each take longer than alone.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HOOK = Path(__file__).resolve().parent / "compile_census"


def read(folder: Path) -> list[dict]:
    """Every logged compile in ``folder``, each with its process id (the file's name)."""
    records = []
    for path in sorted(folder.glob("*.jsonl")):
        for line in path.read_text().splitlines():
            records.append(dict(json.loads(line), pid=int(path.stem)))
    if not records:
        raise SystemExit(f"{folder}: no compiles logged")
    return records


def where(record: dict) -> str:
    """The test file that compiled, or the process's command line outside a test."""
    return record["test"].split("::")[0] or f"(process) {record['argv'][:60]}"


def report(records: list[dict], top: int = 20) -> None:
    total = sum(r["seconds"] for r in records)
    print(f"{len(records)} compiles, {total:.0f} s, in {len({r['pid'] for r in records})} "
          "processes")
    by_key = collections.defaultdict(list)
    for r in sorted(records, key=lambda r: r.get("end", 0)):  # each program's first compile first
        by_key[r["key"]].append(r)
    repeats = [rs for rs in by_key.values() if len(rs) > 1]
    first = sum(rs[0]["seconds"] for rs in repeats)
    again = sum(r["seconds"] for rs in repeats for r in rs[1:])
    print(f"{len(by_key)} programs; {len(repeats)} compiled more than once: their first compiles "
          f"{first:.0f} s, the {sum(len(rs) - 1 for rs in repeats)} repeats {again:.0f} s")
    print(f"\nprograms compiled again, by the repeats' seconds (top {top}):")
    for rs in sorted(repeats, key=lambda rs: -sum(r["seconds"] for r in rs[1:]))[:top]:
        places = sorted({where(r) for r in rs})
        print(f"  {sum(r['seconds'] for r in rs[1:]):7.1f} s  first {rs[0]['seconds']:5.1f} s  "
              f"{rs[0]['module'][:32]:32s} x{len(rs)} in {len({r['pid'] for r in rs})} "
              f"processes: {', '.join(places)[:90]}")
    for title, group in (("module", lambda r: r["module"]), ("test file", where)):
        seconds, count, keys = (collections.defaultdict(float), collections.Counter(),
                                collections.defaultdict(set))
        for r in records:
            seconds[group(r)] += r["seconds"]
            count[group(r)] += 1
            keys[group(r)].add(r["key"])
        print(f"\nby {title} (top {top}):")
        for name in sorted(seconds, key=lambda n: -seconds[n])[:top]:
            print(f"  {seconds[name]:7.1f} s  {count[name]:5d} compiles  {len(keys[name]):5d} "
                  f"programs  {name[:90]}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--log", type=Path, help="folder to log a new run into (must not exist)")
    parser.add_argument("--report", type=Path, help="report the run logged in this folder")
    parser.add_argument("--top", type=int, default=20)
    parser.add_argument("pytest_args", nargs="*", help="after --: pytest's arguments")
    args = parser.parse_args(argv)
    if (args.log is None) == (args.report is None):
        parser.error("give --log DIR (run the suite) or --report DIR (an earlier run)")
    if args.log is not None:
        if args.log.exists():
            parser.error(f"--log {args.log}: already exists")
        path = os.pathsep.join(filter(None, (str(HOOK), os.environ.get("PYTHONPATH"))))
        env = dict(os.environ, JVTRACK_COMPILE_LOG=str(args.log.resolve()), PYTHONPATH=path)
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "pytest", "-p", "no:cacheprovider",
                               *args.pytest_args], env=env)
        print(f"pytest exited {done.returncode} after {time.perf_counter() - start:.0f} s")
    report(read(args.log or args.report), top=args.top)
    return 0


if __name__ == "__main__":
    sys.exit(main())
