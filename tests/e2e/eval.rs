//! The evaluator: matches with a remote side through a real server, tournaments, and the replay
//! page in a real headless browser.

use std::path::{Path, PathBuf};
use std::process::Command;

use eval::remote::play_remote;
use eval::replay::{Header, Replay};
use eval::{tournament, Spec};
use soccer_world::{BuiltIn, WorldConfig};
use trainer::{play_games, play_games_recorded, Policy};

use crate::support::{stopping_client, TestServer};

/// The remote-match tests' games: (games, minutes, seed).
const REMOTE_GAMES: (usize, f32, u64) = (2, 1.0, 2);

fn remote_vs_in_process(home: Spec, home_policy: Policy, addr: String) {
    let (games, minutes, seed) = REMOTE_GAMES;
    let world = WorldConfig::default();
    let mut client = None;
    let remote = play_remote(
        &home,
        &Spec::Remote(addr),
        games,
        minutes,
        &world,
        seed,
        true,
        |seat| {
            assert_eq!(seat.team, "away");
            client = Some(stopping_client(seat, false));
            Ok(())
        },
    )
    .expect("remote match");
    let decisions = client.expect("joined").join().expect("client thread");
    assert!(decisions >= 300, "the client played the games: {decisions}");
    let (local, frames) = play_games_recorded(
        &home_policy,
        &Policy::BuiltIn(BuiltIn::Idle),
        games,
        minutes,
        &world,
        seed,
        true,
    )
    .expect("in process");
    assert_eq!(
        remote.scores, local,
        "a client that stops every robot plays as the idle team"
    );
    // the server's recording (soccer.v1 Recording) is the in-process one, frame for frame
    assert_eq!(remote.frames.len(), games);
    for (g, (r, l)) in remote.frames.iter().zip(&frames).enumerate() {
        assert!(r.len() > 1000, "game {g}: {} frames", r.len());
        assert_eq!(r.len(), l.len(), "game {g}");
        assert!(r == l, "game {g}: the recorded frames differ");
    }
}

#[test]
fn the_built_in_team_scores_against_idle_with_the_remote_test_seed() {
    // keeps the remote-match tests meaningful: their games are not all 0-0
    let (games, minutes, seed) = REMOTE_GAMES;
    let r = play_games(
        &Policy::BuiltIn(BuiltIn::Scripted),
        &Policy::BuiltIn(BuiltIn::Idle),
        games,
        minutes,
        &WorldConfig::default(),
        seed,
    )
    .expect("games");
    assert!(r.iter().map(|g| g[0]).sum::<u32>() > 0, "{r:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_remote_client_plays_a_match_against_a_built_in_team() {
    let server = TestServer::default().await;
    let addr = server.addr.to_string();
    tokio::task::spawn_blocking(move || {
        remote_vs_in_process(
            Spec::BuiltIn(BuiltIn::Scripted),
            Policy::BuiltIn(BuiltIn::Scripted),
            addr,
        )
    })
    .await
    .expect("join");
    server.stop().await;
}

/// A small trained checkpoint (16 windows of the quick preset).
pub fn small_checkpoint(dir: &Path) -> PathBuf {
    let mut c = trainer::TrainConfig::from_file(&PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/quick.toml"
    )))
    .expect("quick preset");
    c.windows = 16;
    c.envs = 4;
    c.eval.every = 0;
    let _ = std::fs::remove_dir_all(dir);
    let mut run = trainer::Run::new(c, dir, &candle_core::Device::Cpu)
        .expect("run")
        .quiet();
    run.run().expect("trains");
    dir.to_path_buf()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_remote_client_plays_a_match_against_a_checkpoint() {
    let server = TestServer::default().await;
    let addr = server.addr.to_string();
    tokio::task::spawn_blocking(move || {
        let dir = std::env::temp_dir().join(format!("e2e-eval-ckpt-{}", std::process::id()));
        let ckpt = small_checkpoint(&dir);
        let agents = eval::load_agents(&ckpt).expect("agents");
        remote_vs_in_process(
            Spec::Checkpoint(ckpt),
            Policy::Agents(Box::new(agents)),
            addr,
        );
        let _ = std::fs::remove_dir_all(&dir);
    })
    .await
    .expect("join");
    server.stop().await;
}

#[test]
fn scripted_outrates_random_in_a_seeded_tournament() {
    let policies = [
        Policy::BuiltIn(BuiltIn::Scripted),
        Policy::BuiltIn(BuiltIn::Random),
    ];
    let world = WorldConfig::default();
    // 4 two-minute games each way: the scripted team scores ~0.4 goals a minute against random
    let play = || tournament::play(&policies, 4, 2.0, &world, 5, || {}).expect("tournament");
    let pairings = play();
    assert_eq!(pairings.len(), 2, "both ways round");
    assert_eq!(pairings, play(), "the same seed gives the same games");
    let r = tournament::elo(2, &tournament::outcomes(&pairings));
    assert!(
        r[0].elo > r[1].elo,
        "scripted {:?} vs random {:?}",
        r[0],
        r[1]
    );
    let m = tournament::matrix(2, &pairings);
    assert!(m[0][1].expect("pair").score_concede_rate > 0.5);
    let dir = std::env::temp_dir().join(format!("e2e-heatmap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let png = dir.join("m.png");
    tournament::heatmap(&png, &["scripted".into(), "random".into()], &pairings).expect("heat-map");
    assert!(std::fs::metadata(&png).expect("png").len() > 1000);
    let _ = std::fs::remove_dir_all(&dir);
}

fn chromium() -> PathBuf {
    let path = std::env::var_os("CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    assert!(
        path.exists(),
        "{} not found: the README's test command installs Debian's chromium (or set CHROMIUM)",
        path.display()
    );
    path
}

fn headless(page: &Path, extra: &[String]) -> std::process::Output {
    let profile = std::env::temp_dir().join(format!("e2e-chromium-{}", std::process::id()));
    Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--window-size=1000,760",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .output()
        .unwrap_or_else(|e| panic!("running chromium on {}: {e}", page.display()))
}

fn body_attr(dom: &str, name: &str) -> String {
    let key = format!("{name}=\"");
    let at = dom
        .find(&key)
        .unwrap_or_else(|| panic!("no {name} in the page's body"))
        + key.len();
    dom[at..].split('"').next().unwrap_or_default().to_string()
}

#[test]
fn the_replay_page_plays_in_headless_chromium() {
    let world = WorldConfig::default();
    let (scores, games) = play_games_recorded(
        &Policy::BuiltIn(BuiltIn::Scripted),
        &Policy::BuiltIn(BuiltIn::Random),
        1,
        1.0,
        &world,
        3,
        true,
    )
    .expect("recorded game");
    assert_eq!(
        games[0].len(),
        1201,
        "every frame of two 30 s halves, and the first"
    );
    let replay = Replay {
        header: Header {
            home: "scripted".into(),
            away: "random".into(),
            seed: 3,
            minutes: 1.0,
            fps: 20.0,
            scores,
            halves: true,
        },
        games,
    };
    let bytes = replay.to_bytes().expect("encode");
    assert_eq!(
        Replay::from_bytes(&bytes).expect("decode").games[0].len(),
        1201
    );
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../target/test-artifacts"
    ));
    std::fs::create_dir_all(&dir).expect("artifacts dir");
    let page = dir.join("replay.html");
    let html = replay.html(0).expect("page");
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no network"
    );
    std::fs::write(&page, html).expect("write page");
    let url = format!("file://{}", page.display());
    // playing: after 3 s of virtual time the page has drawn and advanced ~60 frames
    let out = headless(
        &page,
        &[
            "--virtual-time-budget=3000".into(),
            "--dump-dom".into(),
            url.clone(),
        ],
    );
    let dom = String::from_utf8_lossy(&out.stdout);
    assert_eq!(body_attr(&dom, "data-status"), "ok", "{dom}");
    let frame: u32 = body_attr(&dom, "data-frame").parse().expect("frame");
    assert!(
        (20..=200).contains(&frame),
        "advanced at about 20 frames/s: {frame}"
    );
    // paused and moved to frame 600 (the scrub bar's effect): it stays there
    let out = headless(
        &page,
        &[
            "--virtual-time-budget=2000".into(),
            "--dump-dom".into(),
            format!("{url}?paused&at=600"),
        ],
    );
    let dom = String::from_utf8_lossy(&out.stdout);
    assert_eq!(body_attr(&dom, "data-frame"), "600", "{dom}");
    // a screenshot as the test's artifact
    let shot = dir.join("replay.png");
    let _ = std::fs::remove_file(&shot);
    headless(
        &page,
        &[
            "--virtual-time-budget=5000".into(),
            format!("--screenshot={}", shot.display()),
            url,
        ],
    );
    let png = std::fs::read(&shot).expect("screenshot written");
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_remote_client_that_stops_playing_is_given_up() {
    // short waits, so that a client that never joins is found out in a fraction of a second:
    // the first decision waits the join timeout, the next 20 the deadline each
    let mut cfg = env_server::server::ServerConfig::default();
    cfg.limits.default_deadline = std::time::Duration::from_millis(20);
    cfg.limits.default_join_timeout = std::time::Duration::from_millis(200);
    let server = TestServer::start(cfg).await;
    let addr = server.addr.to_string();
    tokio::task::spawn_blocking(move || {
        let dir = std::env::temp_dir().join(format!("e2e-eval-quit-{}", std::process::id()));
        let ckpt = small_checkpoint(&dir);
        let mut seat = None;
        let err = play_remote(
            &Spec::Checkpoint(ckpt),
            &Spec::Remote(addr),
            1,
            1.0,
            &WorldConfig::default(),
            1,
            false,
            |s| {
                seat = Some(s.clone());
                Ok(())
            },
        )
        .expect_err("a team that never plays is given up");
        assert!(err.to_string().contains("not playing"), "{err:#}");
        assert!(seat.is_some());
        let _ = std::fs::remove_dir_all(&dir);
    })
    .await
    .expect("join");
    server.stop().await;
}

/// Home and away alike (docs/world.md, home and away): a TSHCT policy trained on the default
/// world (`results/replication_v2/seed0/tshct/`: jointed v2, direct kickoff) against itself,
/// 40 five-minute games. The
/// score-concede rate pools ~700 goals (standard error ~0.02), so 0.50 ± 0.05 tells a real
/// side's edge from noise; the decided games' win share over 40 games has a standard error of
/// 0.08, so the 60% bound catches only a gross edge (telling a 10-point edge at two standard
/// errors takes ~100 decided games).
#[test]
fn a_trained_policy_against_itself_wins_as_often_away_as_at_home() {
    let policy = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../results/replication_v2/seed0/tshct/policy"
    ));
    let agents = eval::load_agents(&policy).expect("the committed policy loads");
    let p = Policy::Agents(Box::new(agents));
    let games = play_games(&p, &p, 40, 5.0, &WorldConfig::default(), 777).expect("games");
    let (home, away): (u32, u32) = games.iter().fold((0, 0), |(h, a), g| (h + g[0], a + g[1]));
    let rate = home as f64 / (home + away).max(1) as f64;
    let home_wins = games.iter().filter(|g| g[0] > g[1]).count();
    let decided = games.iter().filter(|g| g[0] != g[1]).count();
    let share = home_wins as f64 / decided.max(1) as f64;
    assert!(home + away > 200, "games with goals: {home}-{away}");
    assert!(
        (rate - 0.5).abs() <= 0.05,
        "home {home} - away {away} goals: rate {rate:.3}"
    );
    assert!(
        (0.4..=0.6).contains(&share),
        "home won {home_wins} of {decided} decided games"
    );
}
