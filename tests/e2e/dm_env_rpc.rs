//! dm_env_rpc.v1 over a real socket: a world plays as the same soccer.v1 match does, two
//! connections play one world in lockstep, refusals come inside the stream, which goes on, and a
//! Reset by one connection interrupts the other's sequence.
//! (DeepMind's own compliance suite runs against the server binary in the Python tests.)

use std::collections::HashMap;

use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::v1 as pb;
use tonic::transport::Channel;

use dm::environment_request::Payload as Req;
use dm::environment_response::Payload as Resp;
use dm::tensor::Payload;

use crate::support::{discrete, TestServer};

/// One dm_env_rpc connection: requests sent in order, each answered by one response (also the
/// FMU worlds' tests, `fmu.rs`).
pub(crate) struct Conn {
    tx: tokio::sync::mpsc::Sender<dm::EnvironmentRequest>,
    rx: tonic::Streaming<dm::EnvironmentResponse>,
}

impl Conn {
    pub(crate) async fn open(server: &TestServer) -> Conn {
        let ch = Channel::from_shared(format!("http://{}", server.addr))
            .expect("url")
            .connect()
            .await
            .expect("connect");
        let mut client = dm::environment_client::EnvironmentClient::new(ch);
        let (tx, rx) = tokio::sync::mpsc::channel(4);
        let rx = client
            .process(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .expect("Process")
            .into_inner();
        Conn { tx, rx }
    }

    pub(crate) async fn send(&mut self, r: Req) -> Resp {
        self.tx
            .send(dm::EnvironmentRequest { payload: Some(r) })
            .await
            .expect("send");
        self.rx
            .message()
            .await
            .expect("the stream goes on")
            .expect("an answer")
            .payload
            .expect("a payload")
    }

    async fn create(&mut self, settings: HashMap<String, dm::Tensor>) -> String {
        match self
            .send(Req::CreateWorld(dm::CreateWorldRequest { settings }))
            .await
        {
            Resp::CreateWorld(r) => r.world_name,
            other => panic!("CreateWorld answered {other:?}"),
        }
    }

    async fn join(&mut self, world: &str, settings: HashMap<String, dm::Tensor>) -> Resp {
        self.send(Req::JoinWorld(dm::JoinWorldRequest {
            world_name: world.into(),
            settings,
        }))
        .await
    }

    async fn step(&mut self, action: Option<[i32; 5]>, obs: &[u64]) -> dm::StepResponse {
        let actions = action
            .map(|a| HashMap::from([(1u64, int32s(&a))]))
            .unwrap_or_default();
        match self
            .send(Req::Step(dm::StepRequest {
                actions,
                requested_observations: obs.to_vec(),
            }))
            .await
        {
            Resp::Step(s) => s,
            other => panic!("Step answered {other:?}"),
        }
    }
}

/// `team` settings for JoinWorld.
fn team(t: &str) -> HashMap<String, dm::Tensor> {
    HashMap::from([("team".to_string(), string(t))])
}

/// A connection that created a world of `seed` with two client teams and joined it as home.
async fn hosting(server: &TestServer, seed: i64) -> (Conn, String) {
    let mut host = Conn::open(server).await;
    let world = host
        .create(HashMap::from([
            ("seed".into(), int(seed)),
            ("away".into(), string("client")),
        ]))
        .await;
    assert!(matches!(
        host.join(&world, team("home")).await,
        Resp::JoinWorld(_)
    ));
    (host, world)
}

fn int(v: i64) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Int64s(dm::tensor::Int64Array { array: vec![v] })),
        shape: vec![],
    }
}

fn string(s: &str) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Strings(dm::tensor::StringArray {
            array: vec![s.into()],
        })),
        shape: vec![],
    }
}

fn int32s(a: &[i32]) -> dm::Tensor {
    dm::Tensor {
        payload: Some(Payload::Int32s(dm::tensor::Int32Array {
            array: a.to_vec(),
        })),
        shape: vec![a.len() as i32],
    }
}

fn floats(t: &dm::Tensor) -> Vec<u32> {
    match &t.payload {
        Some(Payload::Floats(a)) => a.array.iter().map(|v| v.to_bits()).collect(),
        other => panic!("not floats: {other:?}"),
    }
}

fn ints(t: &dm::Tensor) -> Vec<i64> {
    match &t.payload {
        Some(Payload::Int64s(a)) => a.array.clone(),
        other => panic!("not int64s: {other:?}"),
    }
}

const OBSERVATION: u64 = 1;
const REWARD: u64 = 3;
const SCORE: u64 = 9;
const FRAME: u64 = 10;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dm_env_rpc_world_plays_as_the_same_soccer_v1_match_does() {
    let server = TestServer::default().await;
    let mut conn = Conn::open(&server).await;
    let world = conn
        .create(HashMap::from([
            ("seed".into(), int(17)),
            ("away".into(), string("scripted")),
            // the older robot build, so that a setting the mapping dropped shows
            ("robot_version".into(), string("v1")),
        ]))
        .await;
    match conn.join(&world, HashMap::new()).await {
        Resp::JoinWorld(j) => {
            let specs = j.specs.expect("specs");
            assert_eq!(specs.actions[&1].name, "action");
            assert_eq!(specs.observations[&OBSERVATION].shape, vec![5, 46]);
        }
        other => panic!("JoinWorld answered {other:?}"),
    }
    let mut c = server.client().await;
    let m = c
        .create_match(pb::CreateMatchRequest {
            seed: 17,
            worlds: 1,
            home: pb::Driver::Client as i32,
            away: pb::Driver::Scripted as i32,
            global_state: true,
            robot_version: pb::RobotVersion::V1 as i32,
            ..Default::default()
        })
        .await
        .expect("create")
        .into_inner();
    let first = c
        .reset(pb::ResetRequest {
            match_id: m.match_id.clone(),
            token: m.owner_token.clone(),
            worlds: vec![],
        })
        .await
        .expect("reset")
        .into_inner();
    // the first step begins the sequence: no action looked at, the first observation
    let s = conn.step(Some([99; 5]), &[OBSERVATION]).await;
    assert_eq!(s.state, dm::EnvironmentStateType::Running as i32);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        floats(&s.observations[&OBSERVATION]),
        bits(&first.worlds[0].obs)
    );
    for k in 0..60u32 {
        let ids = [(k % 20) as i32, 3, 5, ((k * 7) % 20) as i32, 0];
        let s = conn
            .step(Some(ids), &[OBSERVATION, REWARD, SCORE, FRAME])
            .await;
        let w = c
            .step(pb::StepRequest {
                match_id: m.match_id.clone(),
                token: m.home_token.clone(),
                worlds: discrete(1, ids.map(|i| i as u32)),
                ..Default::default()
            })
            .await
            .expect("step")
            .into_inner()
            .worlds
            .remove(0);
        assert_eq!(
            floats(&s.observations[&OBSERVATION]),
            bits(&w.obs),
            "decision {k}"
        );
        assert_eq!(floats(&s.observations[&REWARD]), bits(&[w.total_reward]));
        assert_eq!(
            ints(&s.observations[&SCORE]),
            vec![w.score_mine as i64, w.score_theirs as i64]
        );
        assert_eq!(ints(&s.observations[&FRAME]), vec![w.frame as i64]);
        let want = if w.terminated {
            dm::EnvironmentStateType::Terminated
        } else if w.truncated {
            dm::EnvironmentStateType::Interrupted
        } else {
            dm::EnvironmentStateType::Running
        };
        assert_eq!(s.state, want as i32, "decision {k}");
        if w.truncated {
            break; // the next dm_env_rpc step begins a new sequence (no decision)
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_connections_play_one_world_in_lockstep_and_refusals_stay_in_the_stream() {
    let server = TestServer::default().await;
    let (mut host, world) = hosting(&server, 4).await;
    let mut guest = Conn::open(&server).await;
    // the home seat is held: a second connection cannot take it
    match guest.join(&world, team("home")).await {
        Resp::Error(e) => {
            assert_eq!(e.code, tonic::Code::FailedPrecondition as i32);
            assert!(e.message.contains("home"), "{}", e.message);
        }
        other => panic!("a second home connection was answered {other:?}"),
    }
    assert!(matches!(
        guest.join(&world, team("away")).await,
        Resp::JoinWorld(_)
    ));
    // an unknown observation UID is refused in the stream; the stream goes on
    match host
        .send(Req::Step(dm::StepRequest {
            actions: HashMap::new(),
            requested_observations: vec![777],
        }))
        .await
    {
        Resp::Error(e) => {
            assert_eq!(e.code, tonic::Code::InvalidArgument as i32);
            assert!(e.message.contains("777"), "{}", e.message);
        }
        other => panic!("UID 777 was answered {other:?}"),
    }
    host.step(None, &[]).await;
    guest.step(None, &[]).await;
    let (mut h, mut g) = (host, guest);
    let play = |mut c: Conn, ids: [i32; 5]| async move {
        let mut last = None;
        for _ in 0..20 {
            last = Some(c.step(Some(ids), &[SCORE, FRAME]).await);
        }
        (c, last.expect("steps"))
    };
    let (a, b) = tokio::join!(play(h, [0; 5]), play(g, [19; 5]));
    (h, g) = (a.0, b.0);
    let (sa, sb) = (a.1, b.1);
    assert_eq!(
        ints(&sa.observations[&FRAME]),
        ints(&sb.observations[&FRAME])
    );
    assert!(
        ints(&sa.observations[&FRAME])[0] >= 20,
        "twenty decisions were played"
    );
    let (score_a, score_b) = (
        ints(&sa.observations[&SCORE]),
        ints(&sb.observations[&SCORE]),
    );
    assert_eq!(
        score_a,
        vec![score_b[1], score_b[0]],
        "one game, each side's view"
    );
    // a joined connection may not destroy its world; after leaving it may
    match h
        .send(Req::DestroyWorld(dm::DestroyWorldRequest {
            world_name: world.clone(),
        }))
        .await
    {
        Resp::Error(e) => assert_eq!(e.code, tonic::Code::FailedPrecondition as i32),
        other => panic!("destroying a joined world was answered {other:?}"),
    }
    assert!(matches!(
        h.send(Req::LeaveWorld(dm::LeaveWorldRequest {})).await,
        Resp::LeaveWorld(_)
    ));
    assert!(matches!(
        h.send(Req::DestroyWorld(dm::DestroyWorldRequest {
            world_name: world
        }))
        .await,
        Resp::DestroyWorld(_)
    ));
    // the other connection's world is gone: its next step is refused, in the stream
    assert!(matches!(
        g.send(Req::Step(dm::StepRequest::default())).await,
        Resp::Error(_)
    ));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reset_by_the_owner_interrupts_the_other_s_sequence_and_a_guest_resets_nothing() {
    let server = TestServer::default().await;
    let (mut host, world) = hosting(&server, 6).await;
    let mut guest = Conn::open(&server).await;
    assert!(matches!(
        guest.join(&world, team("away")).await,
        Resp::JoinWorld(_)
    ));
    host.step(None, &[]).await;
    guest.step(None, &[]).await;
    let play = |mut c: Conn| async move {
        for _ in 0..5 {
            let s = c.step(Some([3; 5]), &[FRAME]).await;
            assert_eq!(s.state, dm::EnvironmentStateType::Running as i32);
        }
        c
    };
    let (mut host, mut guest) = tokio::join!(play(host), play(guest));
    // the guest did not create the world: it holds no owner credential, and neither Reset,
    // ResetWorld nor DestroyWorld is its to call (PERMISSION_DENIED, nothing changed)
    for req in [
        Req::Reset(dm::ResetRequest::default()),
        Req::ResetWorld(dm::ResetWorldRequest {
            world_name: world.clone(),
            settings: HashMap::new(),
        }),
        Req::DestroyWorld(dm::DestroyWorldRequest {
            world_name: world.clone(),
        }),
    ] {
        match guest.send(req).await {
            Resp::Error(e) => assert_eq!(
                e.code,
                tonic::Code::PermissionDenied as i32,
                "{}",
                e.message
            ),
            other => panic!("a guest's reset or destroy was answered {other:?}"),
        }
    }
    assert!(matches!(
        host.send(Req::Reset(dm::ResetRequest::default())).await,
        Resp::Reset(_)
    ));
    // the guest's sequence ended under it: its next step answers INTERRUPTED at once, with the
    // new game's first frame, and plays nothing (no lockstep wait for the host)
    let t0 = std::time::Instant::now();
    let s = guest.step(Some([3; 5]), &[FRAME]).await;
    assert_eq!(s.state, dm::EnvironmentStateType::Interrupted as i32);
    assert!(t0.elapsed() < std::time::Duration::from_millis(500));
    let frame = ints(&s.observations[&FRAME])[0];
    assert!(
        frame < 5,
        "the reset game's frame, not the sixth decision's: {frame}"
    );
    // the next step begins a new sequence where the game stands, playing nothing either
    let s = guest.step(Some([3; 5]), &[FRAME]).await;
    assert_eq!(s.state, dm::EnvironmentStateType::Running as i32);
    assert_eq!(ints(&s.observations[&FRAME])[0], frame);
    server.stop().await;
}
