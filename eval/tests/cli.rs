//! The `eval` binary's `--world` (a world config from a file, its bad key named) and `--both-ways`.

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

    // both differ from the default world (jointed, direct)
    let good = dir.join("simple.toml");
    std::fs::write(
        &good,
        "robot_model = \"simple\"\n[rules]\nno_goal_from_kickoff = \"indirect\"\n",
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
    assert_eq!(json["world"]["robot_model"], "simple");
    assert_eq!(json["world"]["rules"]["no_goal_from_kickoff"], "indirect");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--both-ways`: the first half of the games as named, the rest with the sides swapped on the
/// same seeds, every result read from `--home`'s side: its games are the plain matches' of
/// each way round, the swapped one's score flipped.
#[test]
fn both_ways_swaps_the_sides_for_half_the_games_and_reads_from_the_first() {
    let dir = std::env::temp_dir().join(format!("eval-cli-both-{}", std::process::id()));
    let play = |home: &str, away: &str, games: &str, both: bool, out: &str| -> serde_json::Value {
        let out = dir.join(out);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_eval"));
        cmd.args(["match", "--home", home, "--away", away, "--games", games])
            .args(["--minutes", "2", "--seed", "4", "--out"])
            .arg(&out);
        if both {
            cmd.arg("--both-ways");
        }
        let o = cmd.output().expect("runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(&std::fs::read_to_string(out.join("match.json")).expect("match.json"))
            .expect("json")
    };
    let both = play("scripted", "idle", "2", true, "both");
    assert_eq!(both["home_at_home"], serde_json::json!([true, false]));
    let plain = play("scripted", "idle", "1", false, "plain");
    let swapped = play("idle", "scripted", "1", false, "swapped");
    let r = &both["results"];
    assert_eq!(r[0], plain["results"][0]);
    let s = &swapped["results"][0];
    assert_eq!(
        r[1],
        serde_json::json!([s[1], s[0]]),
        "the away game read from scripted's side"
    );
    assert!(s[1].as_u64().unwrap() > 0, "scripted scored away: {s}");
    let _ = std::fs::remove_dir_all(&dir);
}
