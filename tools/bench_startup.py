"""Benchmark: how long the command line takes to start, side by side with a baseline.

Times, interleaved in one run (so machine load affects all alike), the median wall
time of fresh processes:

- baseline: ``python -c "import numpy, scipy.linalg"`` (the floor any numeric CLI pays);
- ``balance-pin --help``  (target: <= 1.5x baseline);
- ``balance-pin linearize --model thesis-case2 --json``  (target: <= 3x baseline);
- ``balance-pin basin --model thesis-case2 --controller lqr --grid 101 --range 0.6
  --torque-limit 300`` against the map (target: whole command <= 2x the map). The map is
  the **warm** map: ``basin_map`` run a second time in one process (the runs alone), timed
  in fresh processes interleaved with the commands. The ``wall_time_s`` the command
  reports is printed too; it also holds loading the compiled kernel from numba's cache
  on the first map of a process, which the issue counts as overhead of the command.

Prints each median and the ratios; no test depends on it.

Usage: ``python tools/bench_startup.py [--repeats 7] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
CLI = [str(BIN / "balance-pin")] if (BIN / "balance-pin").exists() else [sys.executable, "-m", "balance_pin.cli"]

CASES = {
    "baseline": [sys.executable, "-c", "import numpy, scipy.linalg"],
    "help": CLI + ["--help"],
    "linearize": CLI + ["linearize", "--model", "thesis-case2", "--json"],
}
TARGETS = {"help": 1.5, "linearize": 3.0}


def _time(cmd):
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tempfile.gettempdir())
    return time.perf_counter() - t0


def _basin(out):
    cmd = CLI + ["basin", "--model", "thesis-case2", "--controller", "lqr", "--grid", "101", "--range", "0.6",
                 "--torque-limit", "300", "--out", out, "--json"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t0
    return wall, float(json.loads(r.stdout)["wall_time_s"])


#: One fresh process: the same map twice; prints the second's wall_time_s (the runs alone).
_WARM_MAP = ("from balance_pin.body.registry import load; from balance_pin.studies.basin import basin_map; "
             "m = load('thesis-case2'); kw = dict(grid=101, range_=0.6, t_final=5.0, torque_limit=300.0); "
             "basin_map(m, 'lqr', **kw); print(basin_map(m, 'lqr', **kw).wall_time_s)")


def _warm_map():
    r = subprocess.run([sys.executable, "-c", _WARM_MAP], check=True, capture_output=True, text=True,
                       cwd=tempfile.gettempdir())
    return float(r.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--basin-repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    for cmd in CASES.values():  # warm the file cache and numba's kernel cache
        _time(cmd)
    times = {k: [] for k in CASES}
    for _ in range(args.repeats):
        for k, cmd in CASES.items():
            times[k].append(_time(cmd))
    med = {k: statistics.median(v) for k, v in times.items()}
    report = {"cpu_count": os.cpu_count(), "repeats": args.repeats, "median_s": med,
              "ratio_to_baseline": {k: med[k] / med["baseline"] for k in TARGETS},
              "targets": TARGETS}
    with tempfile.TemporaryDirectory() as d:
        _basin(str(Path(d) / "warm"))
        runs, warm = [], []
        for i in range(args.basin_repeats):  # interleaved: command, then the warm map
            runs.append(_basin(str(Path(d) / f"r{i}")))
            warm.append(_warm_map())
    cmd_s = statistics.median(r[0] for r in runs)
    reported_s = statistics.median(r[1] for r in runs)
    map_s = statistics.median(warm)
    report["basin"] = {"command_s": cmd_s, "map_s": map_s, "ratio": cmd_s / map_s, "target": 2.0,
                       "command_reported_map_s": reported_s, "ratio_to_reported": cmd_s / reported_s}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"start-up, median of {args.repeats} fresh processes each ({os.cpu_count()} CPUs):")
    print(f"  baseline 'import numpy, scipy.linalg': {med['baseline'] * 1e3:7.0f} ms")
    for k, target in TARGETS.items():
        r = med[k] / med["baseline"]
        print(f"  {' '.join(CASES[k][1:]) if CASES[k][0] == sys.executable else ' '.join(['balance-pin'] + CASES[k][1:]):55s}"
              f" {med[k] * 1e3:7.0f} ms  = {r:4.2f}x baseline (target <= {target}x)")
    b = report["basin"]
    print(f"  basin 101x101 lqr command: {b['command_s']:.2f} s; the warm map {b['map_s']:.2f} s: "
          f"{b['ratio']:.2f}x the map (target <= 2x)")
    print(f"    (the command's own wall_time_s, with the kernel's cache load: {b['command_reported_map_s']:.2f} s, "
          f"{b['ratio_to_reported']:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
