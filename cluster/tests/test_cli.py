"""The package without Ray: the command line, the grid, a run's state, progress and the trainer's
command for each state (the main suite runs these)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from soccer_cluster import cli, runs
from soccer_cluster.sweep import Progress


def test_seeds_parse_lists_and_ranges_and_name_a_bad_item():
    assert runs.parse_seeds("0,1,2") == [0, 1, 2]
    assert runs.parse_seeds("0-2 5") == [0, 1, 2, 5]
    with pytest.raises(ValueError, match="'x'"):
        runs.parse_seeds("0,x")
    with pytest.raises(ValueError, match="twice"):
        runs.parse_seeds("1,1")


def test_the_grid_is_every_config_by_every_seed(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text("windows = 100\n")
    b.write_text("")
    g = runs.grid([str(a), str(b)], [0, 1], str(tmp_path / "st"))
    assert [s.key for s in g] == ["a/seed0", "a/seed1", "b/seed0", "b/seed1"]
    assert g[0].out == str((tmp_path / "st" / "a" / "seed0").resolve())
    assert runs.budget(g[0]) == 100 and runs.budget(g[2]) is None
    assert runs.budget(runs.grid([str(a)], [0], str(tmp_path), windows=7)[0]) == 7
    with pytest.raises(ValueError, match="is not a file"):
        runs.grid([str(tmp_path / "missing.toml")], [0], str(tmp_path))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "a.toml").write_text("")
    with pytest.raises(ValueError, match="share the run name a"):
        runs.grid([str(a), str(tmp_path / "other" / "a.toml")], [0], str(tmp_path))


def test_the_trainers_command_is_the_same_for_every_attempt_and_the_trainer_judges(tmp_path):
    """Always --resume with the run's config and seed: the trainer decides fresh, resume
    (checkpoint.old too) or done; the package deletes nothing (runs.state is for the records)."""
    spec = runs.RunSpec("tshct", "/c/tshct.toml", 3, str(tmp_path / "r"), windows=300)
    want = ["trainer", "train", "--resume", "--config", "/c/tshct.toml", "--seed", "3", "--out",
            spec.out, "--windows", "300"]
    assert runs.state(spec.out) == "fresh"
    assert runs.train_command("trainer", spec, ["a:1", "b:2"]) == want + ["--server", "a:1,b:2"]
    (tmp_path / "r" / "checkpoint.old").mkdir(parents=True)
    (tmp_path / "r" / "checkpoint.old" / "manifest.json").write_text("{}")
    assert runs.state(spec.out) == "resume"
    assert runs.train_command("trainer", spec) == want
    runs.touch_atomic(tmp_path / "r" / runs.DONE)
    assert runs.state(spec.out) == "done"
    assert runs.train_command("trainer", spec) == want
    assert not hasattr(runs, "clear_for_fresh")


def test_exits_are_described_by_signal_or_status():
    assert runs.describe_exit(-9) == "killed by SIGKILL"
    assert runs.describe_exit(-15) == "killed by SIGTERM"
    assert runs.describe_exit(1) == "exited with 1"
    assert "lease" in runs.describe_exit(runs.EXIT_LEASE_LOST)


def test_progress_reads_the_windows_of_each_runs_last_metrics_line(tmp_path):
    cfg = tmp_path / "a.toml"
    cfg.write_text("windows = 1000\n")
    specs = runs.grid([str(cfg)], [0, 1], str(tmp_path / "st"))
    p = Progress(specs)
    assert p.line(0, 2).startswith("sweep: 0/2 runs done, 2 running, 0/2,000 windows")
    out = Path(specs[0].out)
    out.mkdir(parents=True)
    with open(out / "metrics.jsonl", "w") as f:
        for w in (100, 500):
            f.write(json.dumps({"episode": w, "charts/x": 1.0}) + "\n")
        f.write('{"episode": 9')  # a line being written
    assert runs.windows_done(specs[0].out) == 500
    line = p.line(1, 1)
    assert "500/2,000 windows" in line and "ETA" in line and "windows/s" in line


def test_attempt_records_append_and_read_back(tmp_path):
    path = tmp_path / ".sweep" / "r-seed0.jsonl"
    runs.record(path, event="start", mode="fresh")
    runs.record(path, event="completed")
    assert [r["event"] for r in runs.read_records(path)] == ["start", "completed"]
    assert runs.read_records(tmp_path / "none.jsonl") == []


def test_the_child_dies_with_the_process_that_started_it(tmp_path):
    """A trainer must not outlive the Ray worker of a lost node (setpriv --pdeathsig KILL)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("Linux only")
    pidfile = tmp_path / "pid"
    parent = subprocess.Popen([sys.executable, "-c", (
        "import sys; from pathlib import Path; from soccer_cluster import runs; "
        f"runs.run_child(['sh', '-c', 'echo $$ > {pidfile}; sleep 60'], Path({str(tmp_path / 'log')!r}))"
    )])
    import time

    for _ in range(100):
        if pidfile.exists() and pidfile.read_text().strip():
            break
        time.sleep(0.05)
    child = int(pidfile.read_text())
    parent.kill()
    parent.wait()
    for _ in range(100):
        try:
            with open(f"/proc/{child}/stat") as f:
                if f.read().split()[2] == "Z":
                    break
        except FileNotFoundError:
            break
        time.sleep(0.05)
    else:
        raise AssertionError(f"the child {child} outlived its parent")


def test_help_needs_no_ray_and_bad_arguments_are_named(capsys):
    for sub in ("sweep", "fleet"):
        r = subprocess.run([sys.executable, "-m", "soccer_cluster", sub, "--help"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and "--address" in r.stdout
    assert cli.main(["sweep", "--configs", "x.toml", "--storage", "/tmp/x", "--seeds", "1,z"]) == 2
    assert "'z'" in capsys.readouterr().err
