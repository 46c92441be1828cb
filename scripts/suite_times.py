#!/usr/bin/env python3
"""The test suite's timing, printed by scripts/test.sh at its end (also when a stage failed).

Reads the stages' wall times (a TSV of stage, seconds, status that test.sh appends to) and the
JUnit reports of cargo-nextest and pytest, and prints: the time of each stage, each Rust test
binary's tests (their summed time, and the span from its first test's start to its last one's
end: nextest runs two tests at a time, of any binaries), the Python tests, and the ten slowest
tests of the suite.

    python3 scripts/suite_times.py STAGES.tsv [JUNIT.xml ...]
"""

import sys
import xml.etree.ElementTree as ET
from datetime import datetime
from pathlib import Path


def fmt(s: float) -> str:
    m, sec = divmod(round(s), 60)
    return f"{m:d} min {sec:02d} s" if m else f"{s:.1f} s"


def stamp(t: str):
    try:
        return datetime.fromisoformat(t.replace("Z", "+00:00")).timestamp()
    except ValueError:
        return None


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    stages = []
    tsv = Path(sys.argv[1])
    if tsv.is_file():
        for line in tsv.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) == 3:
                stages.append((parts[0], float(parts[1]), parts[2]))
    cases = []  # (suite, name, seconds, start)
    for p in map(Path, sys.argv[2:]):
        if not p.is_file():
            continue
        for suite in ET.parse(p).getroot().iter("testsuite"):
            sname = suite.get("name", "?")
            for c in suite.iter("testcase"):
                t = float(c.get("time") or 0)
                start = stamp(c.get("timestamp") or "")
                cases.append((sname, c.get("name", "?"), t, start))

    print("\n== suite timing (wall clock) ==")
    total = 0.0
    for name, secs, status in stages:
        total += secs
        mark = "" if status == "ok" else f"   [{status}]"
        print(f"  {name:<44} {fmt(secs):>14}{mark}")
    print(f"  {'total':<44} {fmt(total):>14}")

    if cases:
        print("\n== tests by binary (count, summed time, span first start to last end) ==")
        by = {}
        for s, _, t, start in cases:
            by.setdefault(s, []).append((t, start))
        for s, rows in sorted(by.items(), key=lambda kv: -sum(t for t, _ in kv[1])):
            summed = sum(t for t, _ in rows)
            starts = [(st, st + t) for t, st in rows if st is not None]
            span = (
                fmt(max(e for _, e in starts) - min(b for b, _ in starts))
                if len(starts) == len(rows)
                else "-"
            )
            print(f"  {s:<44} {len(rows):>4} {fmt(summed):>14} {span:>14}")
        print("\n== ten slowest tests ==")
        for s, n, t, _ in sorted(cases, key=lambda c: -c[2])[:10]:
            print(f"  {fmt(t):>14}  {s} {n}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
