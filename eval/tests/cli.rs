//! The `eval` binary's `--world`: a world config from a file, its bad key named.

use std::path::Path;
use std::process::{Command, Output};

/// `eval match` of the scripted team against idle, one short game, in `world`, writing to `out`.
fn short_match(world: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eval"))
        .args([
            "match", "--home", "scripted", "--away", "idle", "--games", "1",
        ])
        .args(["--minutes", "0.2", "--world"])
        .arg(world)
        .arg("--out")
        .arg(out)
        .output()
        .expect("runs")
}

#[test]
fn match_plays_the_world_a_file_names_and_refuses_a_bad_key() {
    let dir = std::env::temp_dir().join(format!("eval-cli-world-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "robot_modle = \"jointed\"\n").expect("write");
    let out = short_match(&bad, &dir.join("bad"));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("robot_modle") && err.contains("bad.toml"),
        "{err}"
    );
    assert!(
        !dir.join("bad").join("match.json").exists(),
        "nothing written"
    );

    let good = dir.join("jointed.toml");
    std::fs::write(
        &good,
        "robot_model = \"jointed\"\n[rules]\nno_goal_from_kickoff = \"direct\"\n",
    )
    .expect("write");
    let out = short_match(&good, &dir.join("good"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("good").join("match.json")).expect("match.json"),
    )
    .expect("json");
    assert_eq!(json["world"]["robot_model"], "jointed");
    assert_eq!(json["world"]["rules"]["no_goal_from_kickoff"], "direct");
    let _ = std::fs::remove_dir_all(&dir);
}
