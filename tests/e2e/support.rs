//! A real server on an ephemeral loopback port, shut down when the handle drops.

use std::net::SocketAddr;
use std::time::Duration;

use env_server::server::{serve, Limits, ServerConfig};
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_client::SoccerClient;
use tonic::transport::Channel;
use trainer::Seat;

pub struct TestServer {
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    task: Option<tokio::task::JoinHandle<Result<(), env_server::server::StartError>>>,
}

impl TestServer {
    pub async fn start(cfg: ServerConfig) -> TestServer {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("bind loopback");
        let addr = listener.local_addr().expect("addr");
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(serve(listener, cfg, async {
            let _ = rx.await;
        }));
        TestServer {
            addr,
            stop: Some(tx),
            task: Some(task),
        }
    }

    pub async fn default() -> TestServer {
        Self::start(ServerConfig::default()).await
    }

    pub async fn client(&self) -> SoccerClient<Channel> {
        for _ in 0..50 {
            if let Ok(c) = SoccerClient::connect(format!("http://{}", self.addr)).await {
                return c;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        panic!("server at {} did not come up", self.addr);
    }

    pub async fn stop(mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(t) = self.task.take() {
            t.await.expect("server task").expect("server ran cleanly");
        }
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

pub fn limits(max_matches: usize, max_worlds: usize, idle: Duration) -> ServerConfig {
    ServerConfig {
        limits: Limits {
            max_matches,
            max_worlds,
            idle_timeout: idle,
            ..Limits::default()
        },
        reap_every: Duration::from_millis(50),
        ..ServerConfig::default()
    }
}

pub fn discrete(worlds: usize, ids: [u32; 5]) -> Vec<pb::TeamActions> {
    (0..worlds)
        .map(|_| pb::TeamActions {
            discrete: ids.to_vec(),
            ..Default::default()
        })
        .collect()
}

pub fn create(
    seed: u64,
    worlds: u32,
    home: pb::Driver,
    away: pb::Driver,
) -> pb::CreateMatchRequest {
    pb::CreateMatchRequest {
        seed,
        worlds,
        home: home as i32,
        away: away as i32,
        global_state: true,
        ..Default::default()
    }
}

/// A remote team in its own thread and runtime: joins `seat` and stops every robot every
/// decision (raw zero commands: the idle team's) until all games are over, or with
/// `until_closed` until the match is closed (NOT_FOUND). Returns the decisions it played.
pub fn stopping_client(seat: &Seat, until_closed: bool) -> std::thread::JoinHandle<u64> {
    let seat = seat.clone();
    std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        rt.block_on(async move {
            let (_, mut c) = trainer::connect_client(&seat.addr).await.expect("connect");
            let first = c
                .observe(pb::ObserveRequest {
                    match_id: seat.match_id.clone(),
                    token: seat.token.clone(),
                })
                .await
                .expect("observe")
                .into_inner();
            let worlds = first.worlds.len();
            let mut decisions = 0;
            loop {
                let r = c
                    .step(pb::StepRequest {
                        match_id: seat.match_id.clone(),
                        token: seat.token.clone(),
                        worlds: vec![
                            pb::TeamActions {
                                raw: vec![pb::RawCommand::default(); 5],
                                ..Default::default()
                            };
                            worlds
                        ],
                        ..Default::default()
                    })
                    .await;
                let r = match r {
                    Ok(r) => r.into_inner(),
                    Err(e) if until_closed && e.code() == tonic::Code::NotFound => {
                        return decisions
                    }
                    Err(e) => panic!("step: {e}"),
                };
                decisions += 1;
                if !until_closed && r.worlds.iter().all(|w| w.game_over) {
                    return decisions;
                }
            }
        })
    })
}

/// Resets every world of match `match_id` with its owner token; the home team's first
/// observations.
pub async fn reset_all(
    c: &mut SoccerClient<Channel>,
    match_id: &str,
    token: &str,
) -> pb::StepResponse {
    c.reset(pb::ResetRequest {
        match_id: match_id.into(),
        token: token.into(),
        worlds: vec![],
    })
    .await
    .expect("reset")
    .into_inner()
}
