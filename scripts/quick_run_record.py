#!/usr/bin/env python3
"""Writes the record of the README's quick run (docs/quick_run.json) from its run folder and
the check match played on an unused seed:

    cargo run --release -p trainer -- train --out runs/quick          # the default run
    cargo run --release -p eval -- match --home runs/quick --away scripted --games 10 \\
        --minutes 10 --seed 6173 --both-ways --out runs/quick_check
    python3 scripts/quick_run_record.py runs/quick runs/quick_check \\
        --machine "2-core AMD EPYC" --train-seconds 600 > docs/quick_run.json

The trainer's test `the_readmes_quick_run_figures_come_from_the_default_run` then checks that
the record's configuration is configs/quick.toml's (and so the default world's) and that the
README shows the figures of its games.
"""

import argparse
import json
import sys
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="the run folder (config.json, final_match.json)")
    p.add_argument("check", type=Path, help="the check match's --out folder (match.json)")
    p.add_argument("--machine", required=True, help="the machine the run was measured on")
    p.add_argument("--train-seconds", type=float, required=True, help="wall time of the run")
    a = p.parse_args()
    config = json.loads((a.run / "config.json").read_text())
    final = json.loads((a.run / "final_match.json").read_text())
    check = json.loads((a.check / "match.json").read_text())
    if check["away"] != "scripted":
        print(f"{a.check}: a match against the scripted team wanted", file=sys.stderr)
        return 1
    record = {
        "about": "the README's quick run: its configuration, its final match and the check match "
        "on an unused seed (written by scripts/quick_run_record.py)",
        "machine": a.machine,
        "train_seconds": a.train_seconds,
        "config": config,
        "final_match": {k: final[k] for k in ("windows", "minutes", "seed", "results")},
        "check": {k: check[k] for k in ("seed", "minutes", "both_ways", "results")},
    }
    json.dump(record, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
