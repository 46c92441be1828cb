"""The figures of docs/cluster.md, on this machine (run inside a network namespace of its own:
`bash scripts/test_cluster.sh bench`). Prints a line per figure and a final JSON line.

1. Sweep overhead: the same short runs by hand (one after another) and as a sweep on a one-node
   Ray cluster (one at a time too), Ray's start-up apart.
2. A trainer's windows per second with its worlds in process and on a fleet of two env servers
   (the replication preset, and the paper's preset).
3. From those, the projected wall time of the paper's full experiment (5 runs x 3 seeds x 200k
   windows) on N 2-core nodes.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "tests"))
from harness import LocalCluster  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(os.environ.get("SOCCER_BIN_DIR", REPO / "target" / "release"))
CLI = [sys.executable, "-m", "soccer_cluster"]
WORK = Path(os.environ.get("BENCH_DIR", "/tmp/soccer_cluster_bench"))
PAPER_RUNS, PAPER_SEEDS, PAPER_WINDOWS = 5, 3, 200_000


def sh(cmd, **kw) -> float:
    t0 = time.time()
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, **kw)
    if r.returncode != 0:  # the command's own output (Ray's message among it), not a bare status
        raise SystemExit(f"{' '.join(map(str, cmd))} exited with {r.returncode}:\n"
                         f"{(r.stdout + r.stderr)[-4000:]}")
    return time.time() - t0


def last_line(run: Path) -> dict:
    lines = [ln for ln in (run / "metrics.jsonl").read_text().splitlines() if ln.strip()]
    return json.loads(lines[-1])


def windows_per_s(run: Path, cfg: str) -> float:
    """Training windows a second, from the run's own clock (perf/updates_per_s over the run, an
    update every `update_every` windows), so the final evaluation's games are not counted."""
    import tomllib

    every = tomllib.loads(Path(cfg).read_text()).get("learn", {}).get("update_every", 1)
    return float(last_line(run)["perf/updates_per_s"]) * every


def against_scripted(cfg: str, work: Path) -> str:
    """The preset against the scripted team instead of self-play (over --server, self-play's
    warm-up turns are not supported yet: docs/cluster.md). Both the in-process and the fleet
    figure run this same config."""
    text = Path(cfg).read_text()
    if 'opponent = "selfplay"' in text:
        text = text.replace('opponent = "selfplay"', 'opponent = "scripted"')
    elif "[selfplay]" not in text:
        text += '\n[selfplay]\nopponent = "scripted"\n'
    else:
        raise SystemExit(f"{cfg}: cannot set selfplay.opponent")
    out = work / f"{Path(cfg).parent.name}_{Path(cfg).stem}_vs_scripted.toml"
    out.write_text(text)
    return str(out)


def cpu_name() -> str:
    try:
        for ln in open("/proc/cpuinfo"):
            if ln.startswith("model name"):
                return ln.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def main() -> int:
    import shutil

    shutil.rmtree(WORK, ignore_errors=True)
    WORK.mkdir(parents=True)
    out = {"machine": f"{os.cpu_count()}-core {cpu_name()}"}
    configs = [str(REPO / "configs" / "replication" / f"{n}.toml") for n in ("tshct", "vdn")]
    seeds, windows = [0, 1], 200

    # 1. by hand, one run after another
    hand = 0.0
    for c in configs:
        for s in seeds:
            hand += sh([str(BIN / "trainer"), "train", "--config", c, "--seed", str(s),
                        "--windows", str(windows), "--out", str(WORK / "hand" / f"{Path(c).stem}{s}")])
    n = len(configs) * len(seeds)
    print(f"by hand: {n} runs in {hand:.1f} s", flush=True)

    t0 = time.time()
    cluster = LocalCluster(workers=0, head_cpus=2).start()
    startup = time.time() - t0
    try:
        swept = sh(CLI + ["sweep", "--address", cluster.address, "--bin-dir", str(BIN),
                          "--configs", *configs, "--seeds", ",".join(map(str, seeds)),
                          "--storage", str(WORK / "sweep"), "--windows", str(windows),
                          "--cpus-per-run", "2", "--tables", "no", "--progress-every", "60"])
        print(f"sweep: {n} runs in {swept:.1f} s after a {startup:.1f} s cluster start", flush=True)
        out.update(sweep_runs=n, by_hand_s=round(hand, 1), sweep_s=round(swept, 1),
                   ray_start_s=round(startup, 1),
                   sweep_overhead_per_run_s=round((swept - hand) / n, 2))

        # 2. windows per second, in process and on a fleet of two servers
        for label, cfg, w in (("replication", against_scripted(configs[0], WORK), 400),
                              ("paper", against_scripted(str(REPO / "configs" / "paper" / "tshct.toml"),
                                                    WORK), 300)):
            sh([str(BIN / "trainer"), "train", "--config", cfg, "--seed", "0",
                "--windows", str(w), "--out", str(WORK / f"{label}_local")])
            rate_local = windows_per_s(WORK / f"{label}_local", cfg)
            fleet_out = WORK / f"{label}_fleet"
            r = subprocess.run(CLI + ["fleet", "--address", cluster.address, "--bin-dir", str(BIN),
                                      "--config", cfg, "--seed", "0", "--windows", str(w),
                                      "--out", str(fleet_out), "--servers", "2",
                                      "--server-cpus", "0.5", "--trainer-cpus", "1"],
                               capture_output=True, text=True, cwd=REPO, check=True)
            assert json.loads(r.stdout.strip().splitlines()[-1])["attempts"] == 1
            rate_fleet = windows_per_s(fleet_out, cfg)
            out[f"{label}_windows_per_s_in_process"] = round(rate_local, 2)
            out[f"{label}_windows_per_s_fleet"] = round(rate_fleet, 2)
            print(f"{label} preset: {rate_local:.2f} windows/s in process, "
                  f"{rate_fleet:.2f} on a fleet of 2 servers", flush=True)
    finally:
        cluster.stop()

    # 3. the paper's experiment on N 2-core nodes: one run a node at a time (sweep), or each
    # run's worlds on the fleet (the learner's rate)
    runs_total = PAPER_RUNS * PAPER_SEEDS
    per_run_h = PAPER_WINDOWS / out["paper_windows_per_s_in_process"] / 3600
    per_run_fleet_h = PAPER_WINDOWS / out["paper_windows_per_s_fleet"] / 3600
    out["paper_run_h_in_process"] = round(per_run_h, 1)
    out["paper_run_h_fleet"] = round(per_run_fleet_h, 1)
    proj = {}
    for nodes in (1, 3, 5, 15):
        proj[str(nodes)] = round(math.ceil(runs_total / nodes) * per_run_h, 1)
    out["paper_experiment_h_on_n_nodes"] = proj
    print(f"paper run: {per_run_h:.1f} h in process, {per_run_fleet_h:.1f} h on the fleet; "
          f"the experiment on N nodes: {proj}", flush=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
