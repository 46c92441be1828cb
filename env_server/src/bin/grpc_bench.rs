//! gRPC benchmark: starts a server on loopback and prints a final JSON line with the unary
//! Step latency (one world, one client), the same decisions over a Play stream and over a
//! dm_env_rpc Process stream, each beside the same decision in process (overheads are p50
//! minus the in-process p50), the frames/s
//! through gRPC with 64 worlds per call
//! relative to in-process stepping of the same batch, and errors of 32 concurrent clients.
//! The clients connect as this repo's do (`soccer_proto::channel`); the unary Step is also
//! timed over tonic's stock channel, to a second server whose connections are plain TCP
//! streams (`ServerConfig::coalesce_writes` false), and both; and two floors are measured:
//! an empty unary call (health Check) and a bare TCP round trip of 64 bytes between two
//! threads.
//!
//! `cargo run --release -p env_server --bin grpc_bench [-- --steps N]`

use std::time::{Duration, Instant};

use env_server::server::{serve, ServerConfig};
use soccer_proto::channel;
use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_client::SoccerClient;
use soccer_world::{Command, EnvBatch, WorldConfig, N_ROBOTS};
use tonic::transport::Channel;

fn actions(worlds: usize, k: u32) -> Vec<pb::TeamActions> {
    (0..worlds)
        .map(|w| pb::TeamActions {
            discrete: (0..5).map(|s| (k + s + w as u32) % 20).collect(),
            ..Default::default()
        })
        .collect()
}

async fn start_match(c: &mut SoccerClient<Channel>, worlds: u32, frame_skip: u32) -> (String, Tok) {
    let req = pb::CreateMatchRequest {
        seed: 1,
        worlds,
        frame_skip,
        home: pb::Driver::Client as i32,
        away: pb::Driver::Idle as i32,
        ..Default::default()
    };
    let m = c.create_match(req).await.expect("create").into_inner();
    let tok = Tok {
        team: m.home_token,
        owner: m.owner_token,
    };
    reset(c, &m.match_id, &tok).await.expect("reset");
    (m.match_id, tok)
}

/// A match's credentials: the home team's token (Step) and the owner's (Reset, CloseMatch).
#[derive(Clone)]
struct Tok {
    team: String,
    owner: String,
}

/// Starts every world of the match anew.
async fn reset(c: &mut SoccerClient<Channel>, id: &str, token: &Tok) -> Result<(), tonic::Status> {
    c.reset(pb::ResetRequest {
        match_id: id.into(),
        token: token.owner.clone(),
        worlds: vec![],
    })
    .await
    .map(drop)
}

/// Steps; resets when a game ends (short halves keep that rare).
async fn step(
    c: &mut SoccerClient<Channel>,
    id: &str,
    token: &Tok,
    worlds: usize,
    k: u32,
) -> Result<pb::StepResponse, tonic::Status> {
    let r = c
        .step(pb::StepRequest {
            match_id: id.into(),
            token: token.team.clone(),
            worlds: actions(worlds, k),
            ..Default::default()
        })
        .await?
        .into_inner();
    if r.worlds.iter().any(|w| w.game_over) {
        reset(c, id, token).await?;
    }
    Ok(r)
}

/// Decisions are timed a block at a time, every way in turn (round-robin), so that each
/// series sees the same state of the machine (a shared 2-core VM drifts by tens of percent
/// within a minute).
const BLOCK: usize = 100;

fn micros(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e6
}

/// The decision in process: what every overhead is measured against.
struct Local {
    batch: EnvBatch,
    k: u32,
}

impl Local {
    fn new() -> Self {
        let mut cfg = WorldConfig::default();
        cfg.timing.frame_skip = 1;
        Local {
            batch: EnvBatch::new(&cfg, 1, 1).expect("batch"),
            k: 0,
        }
    }

    fn block(&mut self, lat: &mut Vec<f64>) {
        for _ in 0..BLOCK {
            let cmds = vec![[Command::from_action(self.k % 20).unwrap_or(Command::STOP); N_ROBOTS]];
            self.k += 1;
            let t0 = Instant::now();
            self.batch.step(&cmds).expect("step");
            lat.push(micros(t0));
        }
    }
}

/// Unary Steps of one world on a match of its own.
struct Unary {
    c: SoccerClient<Channel>,
    id: String,
    tok: Tok,
    k: u32,
}

impl Unary {
    async fn new(ch: Channel) -> Self {
        let mut c = SoccerClient::new(ch);
        let (id, tok) = start_match(&mut c, 1, 1).await;
        Unary { c, id, tok, k: 0 }
    }

    async fn block(&mut self, lat: &mut Vec<f64>) {
        for _ in 0..BLOCK {
            self.k += 1;
            let t0 = Instant::now();
            step(&mut self.c, &self.id, &self.tok, 1, self.k)
                .await
                .expect("step");
            lat.push(micros(t0));
        }
    }
}

/// The same decisions over a Play stream: one request in flight, each answer awaited.
struct Play {
    c: SoccerClient<Channel>,
    id: String,
    tok: Tok,
    tx: tokio::sync::mpsc::Sender<pb::StepRequest>,
    answers: tonic::Streaming<pb::StepResponse>,
    k: u32,
}

impl Play {
    async fn new(ch: Channel) -> Self {
        let mut c = SoccerClient::new(ch);
        let (id, tok) = start_match(&mut c, 1, 1).await;
        let (tx, rx) = tokio::sync::mpsc::channel::<pb::StepRequest>(1);
        let answers = c
            .play(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .expect("play")
            .into_inner();
        Play {
            c,
            id,
            tok,
            tx,
            answers,
            k: 0,
        }
    }

    async fn block(&mut self, lat: &mut Vec<f64>) {
        for _ in 0..BLOCK {
            self.k += 1;
            let t0 = Instant::now();
            self.tx
                .send(pb::StepRequest {
                    match_id: self.id.clone(),
                    token: self.tok.team.clone(),
                    worlds: actions(1, self.k),
                    ..Default::default()
                })
                .await
                .expect("send");
            let r = self
                .answers
                .message()
                .await
                .expect("streamed step")
                .expect("an answer");
            lat.push(micros(t0));
            if r.worlds.iter().any(|w| w.game_over) {
                // short halves make this rare; the next game, untimed
                reset(&mut self.c, &self.id, &self.tok)
                    .await
                    .expect("reset");
            }
        }
    }
}

/// The same decisions as a dm_env_rpc client plays them: one world against the idle team,
/// frame skip 1, each Step asking for the observation and the reward, one request in flight.
struct DmEnv {
    tx: tokio::sync::mpsc::Sender<dm::EnvironmentRequest>,
    answers: tonic::Streaming<dm::EnvironmentResponse>,
    running: bool,
    k: u32,
}

impl DmEnv {
    async fn new(ch: Channel) -> Self {
        use dm::environment_request::Payload as Req;
        use dm::environment_response::Payload as Resp;
        use dm::tensor::Payload;
        let mut client = dm::environment_client::EnvironmentClient::new(ch);
        let (tx, rx) = tokio::sync::mpsc::channel::<dm::EnvironmentRequest>(1);
        let answers = client
            .process(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
            .expect("process")
            .into_inner();
        let mut env = DmEnv {
            tx,
            answers,
            running: false,
            k: 0,
        };
        let scalar = |p: Payload| dm::Tensor {
            payload: Some(p),
            shape: vec![],
        };
        let int = |v: i64| scalar(Payload::Int64s(dm::tensor::Int64Array { array: vec![v] }));
        let settings = [
            ("seed", int(1)),
            ("frame_skip", int(1)),
            (
                "away",
                scalar(Payload::Strings(dm::tensor::StringArray {
                    array: vec!["idle".into()],
                })),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        let world = match env
            .call(Req::CreateWorld(dm::CreateWorldRequest { settings }))
            .await
        {
            Some(Resp::CreateWorld(r)) => r.world_name,
            other => panic!("CreateWorld answered {other:?}"),
        };
        env.call(Req::JoinWorld(dm::JoinWorldRequest {
            world_name: world,
            settings: Default::default(),
        }))
        .await;
        env
    }

    async fn call(
        &mut self,
        r: dm::environment_request::Payload,
    ) -> Option<dm::environment_response::Payload> {
        self.tx
            .send(dm::EnvironmentRequest { payload: Some(r) })
            .await
            .expect("send");
        self.answers
            .message()
            .await
            .expect("answer")
            .and_then(|r| r.payload)
    }

    async fn block(&mut self, lat: &mut Vec<f64>) {
        use dm::environment_request::Payload as Req;
        use dm::environment_response::Payload as Resp;
        use dm::tensor::Payload;
        let mut timed = 0;
        // a step after a sequence ended begins the next (no decision): not timed
        while timed < BLOCK {
            let ids = (0..5).map(|s| ((self.k + s) % 20) as i32).collect();
            self.k += 1;
            let actions = [(
                1u64,
                dm::Tensor {
                    payload: Some(Payload::Int32s(dm::tensor::Int32Array { array: ids })),
                    shape: vec![5],
                },
            )]
            .into_iter()
            .collect();
            let t0 = Instant::now();
            let r = self
                .call(Req::Step(dm::StepRequest {
                    actions,
                    requested_observations: vec![1, 3],
                }))
                .await;
            if self.running {
                lat.push(micros(t0));
                timed += 1;
            }
            match r {
                Some(Resp::Step(s)) => {
                    self.running = s.state == dm::EnvironmentStateType::Running as i32
                }
                other => panic!("Step answered {other:?}"),
            }
        }
    }
}

/// Empty unary calls (health Check) through the same server: the floor of a call.
struct Empty(tonic_health::pb::health_client::HealthClient<Channel>);

impl Empty {
    async fn block(&mut self, lat: &mut Vec<f64>) {
        for _ in 0..BLOCK {
            let t0 = Instant::now();
            self.0
                .check(tonic_health::pb::HealthCheckRequest::default())
                .await
                .expect("health check");
            lat.push(micros(t0));
        }
    }
}

/// 64-byte round trips over loopback TCP to an echo thread: the floor of any transport
/// between two processes here.
struct Tcp {
    s: std::net::TcpStream,
    echo: Option<std::thread::JoinHandle<()>>,
}

impl Tcp {
    fn new() -> Self {
        use std::io::{Read, Write};
        let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
        let addr = listener.local_addr().expect("addr");
        let echo = std::thread::spawn(move || {
            let (mut s, _) = listener.accept().expect("accept");
            s.set_nodelay(true).expect("nodelay");
            let mut buf = [0u8; 64];
            while s.read_exact(&mut buf).is_ok() {
                if s.write_all(&buf).is_err() {
                    break;
                }
            }
        });
        let s = std::net::TcpStream::connect(addr).expect("connect");
        s.set_nodelay(true).expect("nodelay");
        Tcp {
            s,
            echo: Some(echo),
        }
    }

    fn block(&mut self, lat: &mut Vec<f64>) {
        use std::io::{Read, Write};
        let mut buf = [7u8; 64];
        for _ in 0..BLOCK {
            let t0 = Instant::now();
            self.s.write_all(&buf).expect("write");
            self.s.read_exact(&mut buf).expect("read");
            lat.push(micros(t0));
        }
    }
}

impl Drop for Tcp {
    fn drop(&mut self) {
        let _ = self.s.shutdown(std::net::Shutdown::Both);
        if let Some(echo) = self.echo.take() {
            let _ = echo.join();
        }
    }
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let steps: usize = std::env::args()
        .collect::<Vec<_>>()
        .windows(2)
        .find(|w| w[0] == "--steps")
        .and_then(|w| w[1].parse().ok())
        .unwrap_or(3000);
    // the server on its own multi-threaded runtime, as the env_server binary runs it
    let server_rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("server runtime");
    // and a second one whose connections are plain TCP streams (the comparison)
    let start = |cfg: ServerConfig| {
        let listener = server_rt
            .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
            .expect("bind");
        let addr = listener.local_addr().expect("addr");
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let server = server_rt.spawn(serve(listener, cfg, async {
            let _ = stop_rx.await;
        }));
        (addr, stop_tx, server)
    };
    let (addr, stop, server) = start(ServerConfig::default());
    let (plain_addr, plain_stop, plain_server) = start(ServerConfig {
        coalesce_writes: false,
        ..ServerConfig::default()
    });
    // the client on a runtime of its own, on this thread, as a client process has its own
    // (sharing the server's workers would make each side wait for the other's tasks)
    let client_rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("client runtime");
    let json = client_rt.block_on(client(addr, plain_addr, steps));
    // the client's connections close with its runtime (the server's graceful shutdown waits
    // for them)
    drop(client_rt);
    let _ = (stop.send(()), plain_stop.send(()));
    let _ = server_rt.block_on(server);
    let _ = server_rt.block_on(plain_server);
    println!("{json}");
}

/// Every measurement, from the client's side; returns the final JSON line.
async fn client(
    addr: std::net::SocketAddr,
    plain_addr: std::net::SocketAddr,
    steps: usize,
) -> String {
    tokio::time::sleep(Duration::from_millis(100)).await;
    let url = format!("http://{addr}");
    let ch = channel::connect(url.clone()).await.expect("connect");
    let mut c = SoccerClient::new(ch.clone());

    // 1. latency: one world, frame skip 1 (one 50 ms frame = 5 physics steps per call), every
    // way in turn a block at a time; one block of each first, untimed
    let stock = |url: String| async move {
        Channel::from_shared(url)
            .expect("url")
            .connect()
            .await
            .expect("connect")
    };
    let plain_url = format!("http://{plain_addr}");
    let mut local = Local::new();
    let mut unary = Unary::new(ch.clone()).await;
    // the same over tonic's stock channel (a request's headers and body in two writes), to a
    // server of plain TCP streams (an answer's frames in two writes), and both
    let mut unary_stock = Unary::new(stock(url.clone()).await).await;
    let mut unary_plain =
        Unary::new(channel::connect(plain_url.clone()).await.expect("connect")).await;
    let mut unary_neither = Unary::new(stock(plain_url).await).await;
    let mut play = Play::new(ch.clone()).await;
    let mut dm_env = DmEnv::new(ch.clone()).await;
    let mut empty = Empty(tonic_health::pb::health_client::HealthClient::new(
        ch.clone(),
    ));
    let mut tcp = Tcp::new();
    let mut lat: [Vec<f64>; 9] = Default::default();
    let rounds = steps.div_ceil(BLOCK);
    for round in 0..=rounds {
        local.block(&mut lat[0]);
        unary.block(&mut lat[1]).await;
        unary_stock.block(&mut lat[2]).await;
        play.block(&mut lat[3]).await;
        dm_env.block(&mut lat[4]).await;
        empty.block(&mut lat[5]).await;
        tcp.block(&mut lat[6]);
        unary_plain.block(&mut lat[7]).await;
        unary_neither.block(&mut lat[8]).await;
        if round == 0 {
            lat.iter_mut().for_each(Vec::clear);
        }
    }
    drop(tcp);
    let [inproc, unary_lat, stock_lat, stream_lat, dm_lat, empty_lat, tcp_lat, plain_lat, neither_lat] =
        &mut lat;
    let inproc_p50 = percentile(inproc, 0.5);
    let p50 = percentile(unary_lat, 0.5);
    let p99 = percentile(unary_lat, 0.99);
    let stock_p50 = percentile(stock_lat, 0.5);
    let plain_p50 = percentile(plain_lat, 0.5);
    let neither_p50 = percentile(neither_lat, 0.5);
    let stream_p50 = percentile(stream_lat, 0.5);
    let dm_p50 = percentile(dm_lat, 0.5);
    let empty_p50 = percentile(empty_lat, 0.5);
    let tcp_p50 = percentile(tcp_lat, 0.5);
    let (unary_overhead, stream_overhead) = (p50 - inproc_p50, stream_p50 - inproc_p50);
    let (stock_overhead, dm_overhead) = (stock_p50 - inproc_p50, dm_p50 - inproc_p50);
    let (plain_overhead, neither_overhead) = (plain_p50 - inproc_p50, neither_p50 - inproc_p50);
    eprintln!(
        "{} decisions each way, in blocks of {BLOCK}, every way in turn",
        rounds * BLOCK
    );
    eprintln!("in process: p50 {inproc_p50:.0} µs");
    eprintln!(
        "unary Step, 1 world: p50 {p50:.0} µs, p99 {p99:.0} µs, overhead {unary_overhead:.0} µs"
    );
    eprintln!("  overhead with tonic's stock channel {stock_overhead:.0} µs, to a server of plain TCP streams {plain_overhead:.0} µs, both {neither_overhead:.0} µs");
    eprintln!("Play stream: p50 {stream_p50:.0} µs, overhead {stream_overhead:.0} µs");
    eprintln!("dm_env_rpc Process stream: p50 {dm_p50:.0} µs, overhead {dm_overhead:.0} µs");
    eprintln!("floors: an empty unary call p50 {empty_p50:.0} µs, a 64-byte TCP round trip p50 {tcp_p50:.1} µs");

    // 2. batched: 64 worlds per call vs in-process stepping of the same batch
    let worlds = 64;
    let (id, tok) = start_match(&mut c, worlds as u32, 2).await;
    let calls = 60;
    let t0 = Instant::now();
    for k in 0..calls {
        step(&mut c, &id, &tok, worlds, k).await.expect("step");
    }
    let grpc_fps = (calls as usize * worlds * 2) as f64 / t0.elapsed().as_secs_f64();
    let mut batch = EnvBatch::new(&WorldConfig::default(), worlds, 1).expect("batch");
    let t0 = Instant::now();
    for k in 0..calls {
        let cmds: Vec<_> = (0..worlds)
            .map(|w| [Command::from_action((k + w as u32) % 20).unwrap_or(Command::STOP); N_ROBOTS])
            .collect();
        batch.step(&cmds).expect("step");
    }
    let local_fps = (calls as usize * worlds * 2) as f64 / t0.elapsed().as_secs_f64();
    let ratio = grpc_fps / local_fps;
    eprintln!("64 worlds per call: {grpc_fps:.0} frames/s through gRPC, {local_fps:.0} in process, ratio {ratio:.3}");

    // 3. 32 concurrent clients × 1000 steps, each its own match
    let clients = 32;
    let per = 1000;
    let t0 = Instant::now();
    let mut tasks = Vec::new();
    for _ in 0..clients {
        tasks.push(tokio::spawn(async move {
            let mut c = match channel::connect(format!("http://{addr}")).await {
                Ok(ch) => SoccerClient::new(ch),
                Err(_) => return per as u64,
            };
            let (id, tok) = start_match(&mut c, 1, 1).await;
            let mut errors = 0u64;
            for k in 0..per {
                if step(&mut c, &id, &tok, 1, k as u32).await.is_err() {
                    errors += 1;
                }
            }
            let _ = c
                .close_match(pb::CloseMatchRequest {
                    match_id: id,
                    token: tok.owner,
                })
                .await;
            errors
        }));
    }
    let mut errors = 0;
    for t in tasks {
        errors += t.await.unwrap_or(per as u64);
    }
    let conc_s = t0.elapsed().as_secs_f64();
    eprintln!(
        "{clients} clients × {per} steps: {errors} errors in {conc_s:.1} s ({:.0} steps/s)",
        (clients * per) as f64 / conc_s
    );
    format!(
        "{{\"step_p50_us\": {p50:.0}, \"step_p99_us\": {p99:.0}, \"inprocess_step_p50_us\": {inproc_p50:.0}, \"inprocess_p50_us\": {inproc_p50:.0}, \"stream_p50_us\": {stream_p50:.0}, \"unary_overhead_us\": {unary_overhead:.0}, \"stream_overhead_us\": {stream_overhead:.0}, \"dm_env_rpc_p50_us\": {dm_p50:.0}, \"dm_env_rpc_overhead_us\": {dm_overhead:.0}, \"unary_stock_channel_p50_us\": {stock_p50:.0}, \"unary_stock_channel_overhead_us\": {stock_overhead:.0}, \"unary_plain_server_p50_us\": {plain_p50:.0}, \"unary_plain_server_overhead_us\": {plain_overhead:.0}, \"unary_stock_plain_p50_us\": {neither_p50:.0}, \"unary_stock_plain_overhead_us\": {neither_overhead:.0}, \"empty_unary_p50_us\": {empty_p50:.0}, \"tcp_rtt_p50_us\": {tcp_p50:.1}, \"batched_ratio\": {ratio:.3}, \"grpc_frames_per_s\": {grpc_fps:.0}, \"inprocess_frames_per_s\": {local_fps:.0}, \"concurrent_clients_errors\": {errors}, \"concurrent_steps_per_s\": {:.0}}}",
        (clients * per) as f64 / conc_s
    )
}
