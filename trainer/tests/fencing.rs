//! A run folder has one writer and one judge (docs/cluster.md, "Fencing"): an attempt whose
//! lease a newer one took stops at its next write and writes nothing more; `trainer train
//! --resume` decides fresh, resume (`checkpoint.old` included) or done by itself, and deletes
//! no checkpoint.

use std::path::{Path, PathBuf};
use std::process::Command;

use candle_core::Device;
use trainer::{
    folder_state, read_metrics, Algo, FolderState, Lease, OpponentSpec, Run, TrainConfig,
    DONE_FILE, EXIT_LEASE_LOST,
};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fencing-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn tiny(windows: u64) -> TrainConfig {
    let mut cfg = TrainConfig::from_file(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/quick.toml"
    )))
    .expect("quick preset");
    cfg.algo = Algo::Vdn;
    cfg.windows = windows;
    cfg.envs = 2;
    cfg.log_every = 8;
    cfg.checkpoint_every = 16;
    cfg.eval.every = 0;
    cfg.eval.games = 2;
    cfg.eval.minutes = 0.2;
    cfg.eval.final_games = 0;
    cfg.selfplay.opponent = OpponentSpec::Scripted;
    cfg
}

fn metrics(dir: &Path) -> Vec<String> {
    read_metrics(&dir.join("metrics.jsonl"))
        .expect("metrics")
        .into_iter()
        .map(|mut m| {
            m.retain(|k, _| !k.starts_with("perf/"));
            serde_json::to_string(&m).expect("json")
        })
        .collect()
}

fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for name in [
        "metrics.jsonl",
        "checkpoint/manifest.json",
        "checkpoint/state.bin",
    ] {
        out.push((
            name.into(),
            std::fs::read(dir.join(name)).unwrap_or_default(),
        ));
    }
    out
}

#[test]
fn a_stale_attempt_stops_at_its_next_write_and_writes_nothing() {
    let dir = tmp("stale");
    let mut stale = Run::new(tiny(64), &dir, &Device::Cpu).expect("run").quiet();
    stale.run_until(24).expect("trains");
    // a newer attempt (a retry elsewhere) takes the run over from its checkpoint at 16
    let mut newer = Run::resume(&dir, None, &Device::Cpu)
        .expect("resumes")
        .quiet();
    assert!(newer.lease().epoch() > stale.lease().epoch());
    let before = snapshot(&dir);
    match stale.run_until(64) {
        Err(trainer::Error::LeaseLost { epoch, now, .. }) => {
            assert_eq!(epoch, stale.lease().epoch());
            assert!(now.contains(newer.lease().attempt()), "{now}");
        }
        other => panic!("the stale attempt went on: {other:?}"),
    }
    assert!(stale.checkpoint().is_err() && stale.mark_done().is_err());
    assert_eq!(
        snapshot(&dir),
        before,
        "the stale attempt wrote into the folder"
    );
    assert!(!dir.join("checkpoint.new").exists(), "a save started");
    // the newer one finishes with the metrics of a run never interrupted
    newer.run().expect("trains");
    newer.mark_done().expect("done");
    let straight = tmp("stale-straight");
    Run::new(tiny(64), &straight, &Device::Cpu)
        .expect("run")
        .quiet()
        .run()
        .expect("trains");
    assert_eq!(metrics(&dir), metrics(&straight));
    assert_eq!(folder_state(&dir), FolderState::Done);
}

fn trainer(args: &[&str], envs: &[(&str, &str)]) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_trainer"));
    cmd.args(args).env_remove("TRAINER_FAULT_SAVE");
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd.output().expect("starts the trainer")
}

fn text(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

#[test]
fn resume_judges_fresh_resume_from_checkpoint_old_and_done_and_deletes_nothing() {
    let root = tmp("judge");
    std::fs::create_dir_all(&root).expect("dir");
    let cfg = root.join("tiny.toml");
    std::fs::write(&cfg, toml::to_string(&tiny(48)).expect("toml")).expect("config");
    let cfg_s = cfg.to_str().expect("utf-8");
    let straight = root.join("straight");
    let o = trainer(
        &[
            "train",
            "--config",
            cfg_s,
            "--out",
            straight.to_str().expect("utf-8"),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        straight.join(DONE_FILE).is_file(),
        "the trainer leaves `done`"
    );
    let want = metrics(&straight);

    // fresh: a folder with nothing in it, --resume and --config (what the sweep always passes)
    let run = root.join("run");
    let run_s = run.to_str().expect("utf-8");
    let args = [
        "train", "--resume", "--config", cfg_s, "--seed", "0", "--out", run_s,
    ];
    // killed between the two renames of its second save (step 5 of 8, TRAINER_FAULT_SAVE):
    // the checkpoint at 16 is checkpoint.old, the one at 32 not yet in place
    let o = trainer(&args, &[("TRAINER_FAULT_SAVE", "13")]);
    assert!(!o.status.success());
    assert!(
        text(&o).contains("starting the run from --config"),
        "{}",
        text(&o)
    );
    assert!(!run.join("checkpoint").exists() && run.join("checkpoint.old").is_dir());
    let old_manifest = std::fs::read(run.join("checkpoint.old/manifest.json")).expect("old");
    assert!(matches!(folder_state(&run), FolderState::Resume(d) if d.ends_with("checkpoint.old")));
    // resume: from checkpoint.old, nothing deleted, the metrics of the straight run
    let o = trainer(&args, &[]);
    assert!(o.status.success(), "{}", text(&o));
    let log = text(&o);
    assert!(
        log.contains("from its checkpoint at 16 windows") && log.contains("checkpoint.old"),
        "{log}"
    );
    assert_eq!(metrics(&run), want);
    assert_ne!(
        std::fs::read(run.join("checkpoint/manifest.json")).expect("new"),
        old_manifest
    );
    // done: nothing trained, nothing written
    let before = snapshot(&run);
    let o = trainer(&args, &[]);
    assert!(
        o.status.success() && text(&o).contains("nothing to train"),
        "{}",
        text(&o)
    );
    assert_eq!(snapshot(&run), before);
}

#[test]
fn a_trainer_whose_lease_is_taken_exits_with_its_own_status_and_writes_nothing_more() {
    let root = tmp("taken");
    std::fs::create_dir_all(&root).expect("dir");
    let mut c = tiny(100_000);
    c.log_every = 4;
    c.checkpoint_every = 8;
    let cfg = root.join("long.toml");
    std::fs::write(&cfg, toml::to_string(&c).expect("toml")).expect("config");
    let run = root.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["train", "--config", cfg.to_str().expect("utf-8"), "--out"])
        .arg(&run)
        .env("TRAINER_ATTEMPT", "the-stale-one")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starts");
    let t0 = std::time::Instant::now();
    while !run.join("checkpoint/manifest.json").exists() {
        assert!(t0.elapsed().as_secs() < 300, "no checkpoint in 300 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let lease = Lease::take(&run, "the-newer-one").expect("takes it");
    // the stale trainer may be inside one write already (the fence's window, docs/cluster.md):
    // it must stop at its next check and add at most that one line
    let lines_at_take = std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap_or_default()
        .lines()
        .count();
    let status = loop {
        if let Some(st) = child.try_wait().expect("waits") {
            break st;
        }
        if t0.elapsed().as_secs() > 600 {
            let _ = child.kill();
            panic!("the stale trainer went on after its lease was taken");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .expect("stderr")
        .read_to_string(&mut err)
        .expect("reads");
    assert_eq!(status.code(), Some(EXIT_LEASE_LOST), "{err}");
    assert!(
        err.contains("lease") && err.contains("the-newer-one"),
        "{err}"
    );
    let lines = std::fs::read_to_string(run.join("metrics.jsonl"))
        .expect("metrics")
        .lines()
        .count();
    assert!(
        lines <= lines_at_take + 1,
        "{lines} lines after {lines_at_take}"
    );
    lease
        .check()
        .expect("the newer attempt still holds the lease");
    assert!(!run.join(DONE_FILE).exists());
}
