//! The FMUs (docs/fmi.md) loaded by the server from their .fmu archives (dlopen through
//! `fmu_host`) and served over dm_env_rpc on a real socket: specs from the model description,
//! a sequence stepped to the FMU's end, refusals by name and value inside the stream, and a
//! malformed FMU refused at start.

use std::collections::HashMap;
use std::path::PathBuf;

use env_server::server::ServerConfig;
use soccer_proto::dm_env_rpc::v1 as dm;

use dm::environment_request::Payload as Req;
use dm::environment_response::Payload as Resp;
use dm::tensor::Payload;

use crate::dm_env_rpc::Conn;
use crate::support::TestServer;

/// The built libraries' directory (target/<profile>, above this test's deps/ directory).
fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("exe");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target dir")
        .to_path_buf();
    for lib in ["libsoccer.so", "libbouncing_ball.so"] {
        assert!(
            dir.join(lib).is_file(),
            "{} missing: cargo build -p soccer-fmu -p ball-fmu",
            dir.join(lib).display()
        );
    }
    dir
}

fn bundled() -> (tempdir::Dir, PathBuf, PathBuf) {
    let d = tempdir::Dir::new();
    let lib = lib_dir();
    let soccer = d.0.join("soccer.fmu");
    let ball = d.0.join("bouncing_ball.fmu");
    fmu::fmi3::bundle::<fmu::SoccerModel>(&lib.join("libsoccer.so"), &soccer).expect("bundle");
    fmu::fmi3::bundle::<fmu::BouncingBall>(&lib.join("libbouncing_ball.so"), &ball)
        .expect("bundle");
    (d, soccer, ball)
}

mod tempdir {
    /// A directory removed when dropped.
    pub struct Dir(pub std::path::PathBuf);

    impl Dir {
        pub fn new() -> Dir {
            let p = std::env::temp_dir().join(format!(
                "e2e-fmu-{}-{:?}",
                std::process::id(),
                std::thread::current().id()
            ));
            let _ = std::fs::remove_dir_all(&p);
            std::fs::create_dir_all(&p).expect("tempdir");
            Dir(p)
        }
    }

    impl Drop for Dir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// The FMU worlds' step: any actions by uid (the FMU's own specs), the answer as it came.
impl Conn {
    async fn step_fmu(&mut self, actions: HashMap<u64, dm::Tensor>, obs: &[u64]) -> Resp {
        self.send(Req::Step(dm::StepRequest {
            actions,
            requested_observations: obs.to_vec(),
        }))
        .await
    }
}

fn tensor(p: Payload, shape: &[i32]) -> dm::Tensor {
    dm::Tensor {
        payload: Some(p),
        shape: shape.to_vec(),
    }
}

fn string(s: &str) -> dm::Tensor {
    tensor(
        Payload::Strings(dm::tensor::StringArray {
            array: vec![s.into()],
        }),
        &[],
    )
}

fn int(v: i64) -> dm::Tensor {
    tensor(
        Payload::Int64s(dm::tensor::Int64Array { array: vec![v] }),
        &[],
    )
}

fn error_of(r: Resp) -> String {
    match r {
        Resp::Error(s) => s.message,
        other => panic!("expected a refusal, got {other:?}"),
    }
}

async fn serving() -> (tempdir::Dir, TestServer) {
    let (d, soccer, ball) = bundled();
    let server = TestServer::start(ServerConfig {
        fmus: vec![("soccer".into(), soccer), ("ball".into(), ball)],
        ..ServerConfig::default()
    })
    .await;
    (d, server)
}

async fn create_join(
    c: &mut Conn,
    settings: HashMap<String, dm::Tensor>,
) -> dm::ActionObservationSpecs {
    let world = match c
        .send(Req::CreateWorld(dm::CreateWorldRequest { settings }))
        .await
    {
        Resp::CreateWorld(r) => r.world_name,
        other => panic!("CreateWorld answered {other:?}"),
    };
    match c
        .send(Req::JoinWorld(dm::JoinWorldRequest {
            world_name: world,
            settings: HashMap::new(),
        }))
        .await
    {
        Resp::JoinWorld(r) => r.specs.expect("specs"),
        other => panic!("JoinWorld answered {other:?}"),
    }
}

fn uid(specs: &HashMap<u64, dm::TensorSpec>, name: &str) -> u64 {
    *specs
        .iter()
        .find(|(_, s)| s.name == name)
        .unwrap_or_else(|| panic!("no spec {name}"))
        .0
}

#[tokio::test]
async fn the_soccer_fmu_is_served_to_its_end_and_refusals_name_the_variable() {
    let (_d, server) = serving().await;
    let mut c = Conn::open(&server).await;
    let specs = create_join(
        &mut c,
        HashMap::from([
            ("fmu".into(), string("soccer")),
            ("seed".into(), int(7)),
            ("half_frames".into(), int(20)),
        ]),
    )
    .await;
    let act = uid(&specs.actions, "home_actions");
    assert_eq!(specs.actions[&act].shape, vec![5]);
    assert_eq!(specs.actions[&act].dtype, dm::DataType::Int32 as i32);
    let obs = uid(&specs.observations, "home_obs");
    assert_eq!(specs.observations[&obs].shape, vec![5, 46]);
    let over = uid(&specs.observations, "terminated");
    // the first step starts the sequence
    let Resp::Step(s) = c.step_fmu(HashMap::new(), &[obs]).await else {
        panic!("first step")
    };
    assert_eq!(s.state, dm::EnvironmentStateType::Running as i32);
    let a = || {
        HashMap::from([(
            act,
            tensor(
                Payload::Int32s(dm::tensor::Int32Array {
                    array: vec![0, 0, 16, 16, 0],
                }),
                &[5],
            ),
        )])
    };
    let mut n = 0;
    loop {
        let Resp::Step(s) = c.step_fmu(a(), &[obs, over]).await else {
            panic!("step")
        };
        n += 1;
        let Some(Payload::Floats(f)) = &s.observations[&obs].payload else {
            panic!("floats")
        };
        assert_eq!(f.array.len(), 230);
        if s.state == dm::EnvironmentStateType::Terminated as i32 {
            let Some(Payload::Bools(b)) = &s.observations[&over].payload else {
                panic!("bools")
            };
            assert!(b.array[0], "terminated says the game is over");
            break;
        }
        assert!(n < 100, "no end");
    }
    assert!(
        n >= 20,
        "two halves of 20 frames at 2 frames a decision: {n}"
    );
    // refusals, inside the stream, which goes on
    let _ = c.step_fmu(HashMap::new(), &[]).await;
    let bad = HashMap::from([(
        act,
        tensor(
            Payload::Int32s(dm::tensor::Int32Array {
                array: vec![0, 0, 25, 0, 0],
            }),
            &[5],
        ),
    )]);
    let m = error_of(c.step_fmu(bad, &[]).await);
    assert!(
        m.contains("home_actions = 25") && m.contains("element 2"),
        "{m}"
    );
    let wrong = HashMap::from([(
        act,
        tensor(
            Payload::Floats(dm::tensor::FloatArray {
                array: vec![0.0; 5],
            }),
            &[5],
        ),
    )]);
    let m = error_of(c.step_fmu(wrong, &[]).await);
    assert!(m.contains("INT32"), "{m}");
    let m = error_of(c.step_fmu(HashMap::new(), &[999]).await);
    assert!(m.contains("observation UID 999"), "{m}");
    let m = error_of(
        c.send(Req::CreateWorld(dm::CreateWorldRequest {
            settings: HashMap::from([("fmu".into(), string("soccer")), ("away".into(), int(7))]),
        }))
        .await,
    );
    assert!(m.contains("away = 7"), "{m}");
    assert!(matches!(
        c.step_fmu(HashMap::new(), &[obs]).await,
        Resp::Step(_)
    ));
    server.stop().await;
}

#[tokio::test]
async fn the_ball_fmu_is_served_and_a_reset_starts_it_again() {
    let (_d, server) = serving().await;
    let mut c = Conn::open(&server).await;
    let specs = create_join(&mut c, HashMap::from([("fmu".into(), string("ball"))])).await;
    let thrust = uid(&specs.actions, "thrust");
    let h = uid(&specs.observations, "h");
    let height = |r: Resp| match r {
        Resp::Step(s) => match &s.observations[&h].payload {
            Some(Payload::Doubles(d)) => d.array[0],
            p => panic!("{p:?}"),
        },
        other => panic!("{other:?}"),
    };
    assert_eq!(height(c.step_fmu(HashMap::new(), &[h]).await), 1.0);
    let push = |v: f64| {
        HashMap::from([(
            thrust,
            tensor(
                Payload::Doubles(dm::tensor::DoubleArray { array: vec![v] }),
                &[],
            ),
        )])
    };
    let mut last = 1.0;
    for _ in 0..10 {
        last = height(c.step_fmu(push(0.0), &[h]).await);
    }
    assert!(last < 1.0, "it falls: {last}");
    let m = error_of(c.step_fmu(push(f64::NAN), &[]).await);
    assert!(m.contains("thrust") && m.contains("NaN"), "{m}");
    assert!(matches!(
        c.send(Req::Reset(dm::ResetRequest {
            settings: HashMap::new()
        }))
        .await,
        Resp::Reset(_)
    ));
    assert_eq!(height(c.step_fmu(HashMap::new(), &[h]).await), 1.0);
    server.stop().await;
}

#[tokio::test]
async fn a_malformed_fmu_is_refused_at_start_by_name() {
    let d = tempdir::Dir::new();
    let bad = d.0.join("bad.fmu");
    std::fs::write(&bad, b"not a zip").expect("write");
    let cfg = ServerConfig {
        fmus: vec![("bad".into(), bad)],
        ..ServerConfig::default()
    };
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let e = env_server::server::serve(listener, cfg, std::future::pending())
        .await
        .expect_err("a malformed FMU stops the start");
    let m = e.to_string();
    assert!(
        m.contains("FMU bad") && m.contains("not a zip archive"),
        "{m}"
    );
}
