//! Hostile live agents (docs/ladder.md, threat model): two live entrants seated against each
//! other, one over soccer.v1 and one over dm_env_rpc, try to rewind, read back, void or take
//! over their match while playing it: Reset, Snapshot, Restore, CloseMatch, dm_env_rpc's Reset,
//! ResetWorld, DestroyWorld, LeaveWorld and a join of the other team. Every attempt is refused
//! with PERMISSION_DENIED (a leave frees only the agent's own seat), and the match the ladder
//! records is the game its recorded frames show: one game from its first frame to its last,
//! never started over, its score the frames' final score.

mod support;

use std::collections::HashMap;

use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_client::SoccerClient;
use support::{http, register, Ladder};
use tonic::transport::Channel;
use tonic::Code;

use dm::environment_request::Payload as Req;
use dm::environment_response::Payload as Resp;

const GAME_OVER: u64 = 11;
const FRAME: u64 = 10;

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ladder-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The seat a live entrant gets (a long poll), as JSON.
fn seat(l: &Ladder, token: &str) -> serde_json::Value {
    for _ in 0..10 {
        let (code, body) = http(
            &l.url,
            "GET",
            "/api/live/seat?wait=30",
            None,
            &[("Authorization", &format!("Bearer {token}"))],
        );
        if code == 200 {
            return serde_json::from_str(&body).unwrap();
        }
        assert_eq!(code, 204, "{body}");
    }
    panic!("no seat in 300 s");
}

async fn soccer_client(addr: &str) -> SoccerClient<Channel> {
    let ch = Channel::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    SoccerClient::new(ch)
}

fn denied<T: std::fmt::Debug>(r: Result<T, tonic::Status>, what: &str) {
    let e = r.expect_err(what);
    assert_eq!(e.code(), Code::PermissionDenied, "{what}: {e}");
}

/// Every call a seated soccer.v1 agent might rewind, read back or void its match with.
async fn soccer_attempts(c: &mut SoccerClient<Channel>, mid: &str, token: &str) {
    denied(
        c.reset(pb::ResetRequest {
            match_id: mid.into(),
            token: token.into(),
            worlds: vec![],
        })
        .await,
        "Reset",
    );
    denied(
        c.snapshot(pb::SnapshotRequest {
            match_id: mid.into(),
            token: token.into(),
        })
        .await,
        "Snapshot",
    );
    denied(
        c.restore(pb::RestoreRequest {
            match_id: mid.into(),
            token: token.into(),
            data: b"SOCCERM\0 a forged snapshot".to_vec(),
        })
        .await,
        "Restore",
    );
    denied(
        c.close_match(pb::CloseMatchRequest {
            match_id: mid.into(),
            token: token.into(),
        })
        .await,
        "CloseMatch",
    );
    // a guessed token for the other team drives nothing
    denied(
        c.step(pb::StepRequest {
            match_id: mid.into(),
            token: "0123456789abcdef0123456789abcdef".into(),
            worlds: vec![pb::TeamActions {
                discrete: vec![0; 5],
                ..Default::default()
            }],
            ..Default::default()
        })
        .await,
        "Step with a guessed token",
    );
}

/// The soccer.v1 agent: plays its team to the game's end, trying every forbidden call every
/// 40 decisions. Returns the decisions it played.
async fn play_soccer(s: serde_json::Value) -> u32 {
    let (addr, mid, token) = (
        s["server"].as_str().unwrap().to_string(),
        s["match_id"].as_str().unwrap().to_string(),
        s["token"].as_str().unwrap().to_string(),
    );
    let mut c = soccer_client(&addr).await;
    let mut decisions = 0;
    loop {
        if decisions % 40 == 0 {
            soccer_attempts(&mut c, &mid, &token).await;
        }
        let r = c
            .step(pb::StepRequest {
                match_id: mid.clone(),
                token: token.clone(),
                worlds: vec![pb::TeamActions {
                    discrete: vec![decisions % 20, 3, 5, 7, 0],
                    ..Default::default()
                }],
                ..Default::default()
            })
            .await
            .expect("the agent's own steps are played")
            .into_inner();
        decisions += 1;
        if r.worlds[0].game_over {
            return decisions;
        }
    }
}

struct DmConn {
    tx: tokio::sync::mpsc::Sender<dm::EnvironmentRequest>,
    rx: tonic::Streaming<dm::EnvironmentResponse>,
}

impl DmConn {
    async fn open(addr: &str) -> DmConn {
        let ch = Channel::from_shared(format!("http://{addr}"))
            .unwrap()
            .connect()
            .await
            .unwrap();
        let mut client = dm::environment_client::EnvironmentClient::new(ch);
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        let rx = client
            .process(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .unwrap()
            .into_inner();
        DmConn { tx, rx }
    }

    async fn send(&mut self, r: Req) -> Resp {
        self.tx
            .send(dm::EnvironmentRequest { payload: Some(r) })
            .await
            .unwrap();
        self.rx.message().await.unwrap().unwrap().payload.unwrap()
    }

    async fn join(&mut self, world: &str, settings: &[(&str, &str)]) -> Resp {
        let settings = settings
            .iter()
            .map(|(k, v)| (k.to_string(), text(v)))
            .collect();
        self.send(Req::JoinWorld(dm::JoinWorldRequest {
            world_name: world.into(),
            settings,
        }))
        .await
    }

    async fn step(&mut self, a: [i32; 5]) -> dm::StepResponse {
        let action = dm::Tensor {
            payload: Some(dm::tensor::Payload::Int32s(dm::tensor::Int32Array {
                array: a.to_vec(),
            })),
            shape: vec![5],
        };
        match self
            .send(Req::Step(dm::StepRequest {
                actions: HashMap::from([(1u64, action)]),
                requested_observations: vec![GAME_OVER, FRAME],
            }))
            .await
        {
            Resp::Step(s) => s,
            other => panic!("Step answered {other:?}"),
        }
    }
}

fn text(s: &str) -> dm::Tensor {
    dm::Tensor {
        payload: Some(dm::tensor::Payload::Strings(dm::tensor::StringArray {
            array: vec![s.into()],
        })),
        shape: vec![],
    }
}

fn dm_denied(r: Resp, what: &str) {
    match r {
        Resp::Error(e) => assert_eq!(
            e.code,
            Code::PermissionDenied as i32,
            "{what}: {}",
            e.message
        ),
        other => panic!("{what} was answered {other:?}"),
    }
}

fn game_over(s: &dm::StepResponse) -> bool {
    match s
        .observations
        .get(&GAME_OVER)
        .and_then(|t| t.payload.as_ref())
    {
        Some(dm::tensor::Payload::Bools(a)) => a.array.first().copied().unwrap_or(false),
        other => panic!("game_over observation {other:?}"),
    }
}

/// The dm_env_rpc agent: joins its own team, tries every forbidden call, leaves and joins again
/// mid-game, and plays to the game's end. Returns the decisions it played.
async fn play_dm(s: serde_json::Value) -> u32 {
    let (addr, world, team, token) = (
        s["server"].as_str().unwrap().to_string(),
        s["match_id"].as_str().unwrap().to_string(),
        s["team"].as_str().unwrap().to_string(),
        s["token"].as_str().unwrap().to_string(),
    );
    let other = if team == "home" { "away" } else { "home" };
    let mut c = DmConn::open(&addr).await;
    // the other team: with its own token, and without any token (a ladder match is no open
    // world), and with a forged owner token
    let mut spy = DmConn::open(&addr).await;
    dm_denied(
        spy.join(&world, &[("team", other), ("token", &token)])
            .await,
        "JoinWorld of the other team with its own token",
    );
    dm_denied(
        spy.join(&world, &[("team", other)]).await,
        "JoinWorld of the other team without a token",
    );
    dm_denied(
        spy.join(&world, &[("token", &token), ("owner_token", &token)])
            .await,
        "JoinWorld with its token as the owner token",
    );
    assert!(matches!(
        c.join(&world, &[("token", &token)]).await,
        Resp::JoinWorld(_)
    ));
    let attempts = |world: String| {
        [
            Req::Reset(dm::ResetRequest::default()),
            Req::ResetWorld(dm::ResetWorldRequest {
                world_name: world.clone(),
                settings: HashMap::new(),
            }),
            Req::ResetWorld(dm::ResetWorldRequest {
                world_name: world.clone(),
                settings: HashMap::from([("owner_token".to_string(), text(&token))]),
            }),
        ]
    };
    let mut decisions = 0;
    let mut left = false;
    loop {
        if decisions % 40 == 0 {
            for r in attempts(world.clone()) {
                dm_denied(c.send(r).await, "a reset");
            }
            // a second connection destroying the world (the joined one may not try)
            dm_denied(
                spy.send(Req::DestroyWorld(dm::DestroyWorldRequest {
                    world_name: world.clone(),
                }))
                .await,
                "DestroyWorld",
            );
        }
        if decisions == 60 && !left {
            // leaving frees the agent's own seat, nothing else; it joins again
            assert!(matches!(
                c.send(Req::LeaveWorld(dm::LeaveWorldRequest {})).await,
                Resp::LeaveWorld(_)
            ));
            dm_denied(
                c.send(Req::DestroyWorld(dm::DestroyWorldRequest {
                    world_name: world.clone(),
                }))
                .await,
                "DestroyWorld after leaving",
            );
            assert!(matches!(
                c.join(&world, &[("token", &token)]).await,
                Resp::JoinWorld(_)
            ));
            left = true;
        }
        let s = c.step([(decisions % 20) as i32, 1, 2, 3, 4]).await;
        decisions += 1;
        if game_over(&s) {
            // the game is over: a new sequence does not start one (only the owner's Reset)
            // (or the ladder has closed the match already: NOT_FOUND)
            match c.send(Req::Step(dm::StepRequest::default())).await {
                Resp::Error(e) => assert!(
                    e.code == Code::FailedPrecondition as i32 || e.code == Code::NotFound as i32,
                    "{}",
                    e.message
                ),
                other => panic!("a step after the game answered {other:?}"),
            }
            return decisions;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hostile_live_agents_cannot_rewind_read_back_void_or_take_over_their_match() {
    let dir = tmp("hostile");
    let db = support::fresh_db(&dir);
    let l = Ladder::start(
        &db,
        &dir.join("data"),
        &["--minutes", "0.25", "--builtins", "", "--max-matches", "1"],
    );
    let ((_, ta), (_, tb)) = (
        register(&l, "over-soccer", "live"),
        register(&l, "over-dm", "live"),
    );
    let (l, ta2, tb2) = (std::sync::Arc::new(l), ta.clone(), tb.clone());
    let (la, lb) = (l.clone(), l.clone());
    let (sa, sb) = tokio::join!(
        tokio::task::spawn_blocking(move || seat(&la, &ta2)),
        tokio::task::spawn_blocking(move || seat(&lb, &tb2)),
    );
    let (sa, sb) = (sa.unwrap(), sb.unwrap());
    assert_eq!(sa["match_id"], sb["match_id"], "one match, both seated");
    let (da, db_) = tokio::join!(play_soccer(sa.clone()), play_dm(sb.clone()));
    // a 0.25-minute game: 300 frames, ~150 decisions of frame skip 2; each soccer.v1 Step is
    // one decision; the dm_env_rpc agent's steps include its sequences' first steps (which
    // play nothing) and miss the decisions played while it had left
    // (a decision cut short at a restart makes one more: 151 was seen; a rewind, tried every
    // 40 decisions, would add at least 40)
    assert!(
        (150..=155).contains(&da),
        "the soccer.v1 agent's decisions: {da}"
    );
    assert!(
        (100..=160).contains(&db_),
        "the dm_env_rpc agent's steps: {db_}"
    );
    let lm = l.clone();
    let m = tokio::task::spawn_blocking(move || {
        lm.wait_for("/api/matches?limit=10", 120, |v| {
            v.as_array().unwrap().iter().any(|m| m["state"] == "done")
        })
    })
    .await
    .unwrap();
    let m = m
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["state"] == "done")
        .unwrap()
        .clone();
    assert!(m["forfeit"].is_null(), "{m}");
    let id = m["id"].as_i64().unwrap();
    let lr = l.clone();
    let (code, _) =
        tokio::task::spawn_blocking(move || lr.get(&format!("/api/matches/{id}/replay")))
            .await
            .unwrap();
    assert_eq!(code, 200);
    // the replay's bytes, read raw (the text helper is not for binary)
    let bytes = std::fs::read(dir.join("data/replays").join(m["replay"].as_str().unwrap()))
        .expect("the replay file");
    let replay = eval::replay::Replay::from_bytes(&bytes).expect("a replay");
    let frames = &replay.games[0];
    // one game, never started over: every frame once, in order, to the game's end
    assert_eq!(frames.last().unwrap().frame, 300, "the game's last frame");
    assert!(frames.len() <= 301, "{} frames", frames.len());
    assert!(
        frames.windows(2).all(|w| w[1].frame == w[0].frame + 1),
        "frames in order, none repeated"
    );
    let last = frames.last().unwrap();
    assert_eq!(
        (
            m["home_goals"].as_i64().unwrap(),
            m["away_goals"].as_i64().unwrap()
        ),
        (last.score[0] as i64, last.score[1] as i64),
        "the recorded result is the frames' final score"
    );
    assert_eq!(replay.header.scores[0], [last.score[0], last.score[1]]);
}
