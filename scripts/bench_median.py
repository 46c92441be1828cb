#!/usr/bin/env python3
"""Runs a benchmark binary several times and prints, per key of its final JSON line, the
median with the lowest and highest value (last line: JSON).

    python3 scripts/bench_median.py 7 target/release/grpc_bench [ARGS...]
"""

import json
import statistics
import subprocess
import sys


def main() -> None:
    if len(sys.argv) < 3 or not sys.argv[1].isdigit():
        sys.exit("usage: bench_median.py RUNS BINARY [ARGS...]")
    runs, cmd = int(sys.argv[1]), sys.argv[2:]
    results = []
    for i in range(runs):
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        line = out.strip().splitlines()[-1]
        results.append(json.loads(line))
        print(f"run {i + 1}/{runs}: {line}", file=sys.stderr)
    summary = {
        key: {
            "median": statistics.median(r[key] for r in results),
            "min": min(r[key] for r in results),
            "max": max(r[key] for r in results),
        }
        for key in results[0]
    }
    for key, s in summary.items():
        print(f"{key:34} {s['median']:>10g}  ({s['min']:g}–{s['max']:g})", file=sys.stderr)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
