//! gRPC benchmark: starts a server on loopback and prints a final JSON line with the unary
//! Step latency (one world, one client), the same decisions over a Play stream and over a
//! dm_env_rpc Process stream, each beside the same decision in process (overheads are p50
//! minus the in-process p50), the frames/s
//! through gRPC with 64 worlds per call
//! relative to in-process stepping of the same batch, and errors of 32 concurrent clients.
//!
//! `cargo run --release -p env_server --bin grpc_bench [-- --steps N]`

use std::time::{Duration, Instant};

use env_server::server::{serve, ServerConfig};
use soccer_proto::dm_env_rpc::v1 as dm;
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_client::SoccerClient;
use soccer_world::{Command, EnvBatch, WorldConfig, N_ROBOTS};
use tonic::transport::Channel;

fn actions(worlds: usize, k: u32) -> Vec<pb::TeamActions> {
    (0..worlds)
        .map(|w| pb::TeamActions {
            discrete: (0..5).map(|s| (k + s + w as u32) % 20).collect(),
            raw: vec![],
        })
        .collect()
}

async fn start_match(
    c: &mut SoccerClient<Channel>,
    worlds: u32,
    frame_skip: u32,
) -> (String, String) {
    let req = pb::CreateMatchRequest {
        seed: 1,
        worlds,
        frame_skip,
        home: pb::Driver::Client as i32,
        away: pb::Driver::Idle as i32,
        ..Default::default()
    };
    let m = c.create_match(req).await.expect("create").into_inner();
    c.reset(pb::ResetRequest {
        match_id: m.match_id.clone(),
        token: m.home_token.clone(),
        worlds: vec![],
    })
    .await
    .expect("reset");
    (m.match_id, m.home_token)
}

/// Steps; resets when a game ends (short halves keep that rare).
async fn step(
    c: &mut SoccerClient<Channel>,
    id: &str,
    token: &str,
    worlds: usize,
    k: u32,
) -> Result<pb::StepResponse, tonic::Status> {
    let r = c
        .step(pb::StepRequest {
            match_id: id.into(),
            token: token.into(),
            worlds: actions(worlds, k),
            ..Default::default()
        })
        .await?
        .into_inner();
    if r.worlds.iter().any(|w| w.game_over) {
        c.reset(pb::ResetRequest {
            match_id: id.into(),
            token: token.into(),
            worlds: vec![],
        })
        .await?;
    }
    Ok(r)
}

/// The same decisions as a dm_env_rpc client plays them: one world against the idle team,
/// frame skip 1, each Step asking for the observation and the reward, one request in flight.
async fn dm_env_rpc_latencies(addr: &str, steps: usize) -> Vec<f64> {
    use dm::environment_request::Payload as Req;
    use dm::environment_response::Payload as Resp;
    use dm::tensor::Payload;
    let ch = Channel::from_shared(format!("http://{addr}"))
        .expect("url")
        .connect()
        .await
        .expect("connect");
    let mut client = dm::environment_client::EnvironmentClient::new(ch);
    let (tx, rx) = tokio::sync::mpsc::channel::<dm::EnvironmentRequest>(1);
    let mut answers = client
        .process(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("process")
        .into_inner();
    let send = |r: Req| {
        let tx = tx.clone();
        async move {
            tx.send(dm::EnvironmentRequest { payload: Some(r) })
                .await
                .expect("send")
        }
    };
    let scalar = |p: Payload| dm::Tensor {
        payload: Some(p),
        shape: vec![],
    };
    let settings = [
        (
            "seed",
            scalar(Payload::Int64s(dm::tensor::Int64Array { array: vec![1] })),
        ),
        (
            "frame_skip",
            scalar(Payload::Int64s(dm::tensor::Int64Array { array: vec![1] })),
        ),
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
    send(Req::CreateWorld(dm::CreateWorldRequest { settings })).await;
    let world = match answers
        .message()
        .await
        .expect("answer")
        .and_then(|r| r.payload)
    {
        Some(Resp::CreateWorld(r)) => r.world_name,
        other => panic!("CreateWorld answered {other:?}"),
    };
    send(Req::JoinWorld(dm::JoinWorldRequest {
        world_name: world,
        settings: Default::default(),
    }))
    .await;
    answers.message().await.expect("join");
    let mut lat = Vec::with_capacity(steps);
    // a step after a sequence ended begins the next (no decision): not timed
    let (mut running, mut k) = (false, 0u32);
    while lat.len() < steps {
        let ids = (0..5).map(|s| ((k + s) % 20) as i32).collect();
        k += 1;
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
        send(Req::Step(dm::StepRequest {
            actions,
            requested_observations: vec![1, 3],
        }))
        .await;
        let r = answers
            .message()
            .await
            .expect("answer")
            .and_then(|r| r.payload);
        if running {
            lat.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        match r {
            Some(Resp::Step(s)) => running = s.state == dm::EnvironmentStateType::Running as i32,
            other => panic!("Step answered {other:?}"),
        }
    }
    lat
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
    let listener = server_rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .expect("bind");
    let addr = listener.local_addr().expect("addr");
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let server = server_rt.spawn(serve(listener, ServerConfig::default(), async {
        let _ = stop_rx.await;
    }));
    // the client on a runtime of its own, on this thread, as a client process has its own
    // (sharing the server's workers would make each side wait for the other's tasks)
    let client_rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("client runtime");
    let json = client_rt.block_on(client(addr, steps));
    // the client's connections close with its runtime (the server's graceful shutdown waits
    // for them)
    drop(client_rt);
    let _ = stop_tx.send(());
    let _ = server_rt.block_on(server);
    println!("{json}");
}

/// Every measurement, from the client's side; returns the final JSON line.
async fn client(addr: std::net::SocketAddr, steps: usize) -> String {
    tokio::time::sleep(Duration::from_millis(100)).await;
    let mut c = SoccerClient::connect(format!("http://{addr}"))
        .await
        .expect("connect");

    // 1. latency: one world, frame skip 1 (one 50 ms frame = 5 physics steps per call)
    let (id, tok) = start_match(&mut c, 1, 1).await;
    let mut lat = Vec::with_capacity(steps);
    for k in 0..steps {
        let t0 = Instant::now();
        step(&mut c, &id, &tok, 1, k as u32).await.expect("step");
        lat.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let p50 = percentile(&mut lat, 0.5);
    let p99 = percentile(&mut lat, 0.99);
    // the same decision in process, to separate the protocol's cost from the physics
    let mut cfg = WorldConfig::default();
    cfg.timing.frame_skip = 1;
    let mut local = EnvBatch::new(&cfg, 1, 1).expect("batch");
    let mut inproc = Vec::with_capacity(steps);
    for k in 0..steps {
        let cmds = vec![[Command::from_action(k as u32 % 20).unwrap_or(Command::STOP); N_ROBOTS]];
        let t0 = Instant::now();
        local.step(&cmds).expect("step");
        inproc.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let inproc_p50 = percentile(&mut inproc, 0.5);
    eprintln!("unary Step, 1 world: p50 {p50:.0} µs, p99 {p99:.0} µs; the same decision in process: p50 {inproc_p50:.0} µs");
    // the same decisions over a Play stream: one request in flight, each answer awaited
    let (id, tok) = start_match(&mut c, 1, 1).await;
    let (tx, rx) = tokio::sync::mpsc::channel::<pb::StepRequest>(1);
    let mut answers = c
        .play(tokio_stream::wrappers::ReceiverStream::new(rx))
        .await
        .expect("play")
        .into_inner();
    let mut stream_lat = Vec::with_capacity(steps);
    for k in 0..steps {
        let t0 = Instant::now();
        tx.send(pb::StepRequest {
            match_id: id.clone(),
            token: tok.clone(),
            worlds: actions(1, k as u32),
            ..Default::default()
        })
        .await
        .expect("send");
        let r = answers
            .message()
            .await
            .expect("streamed step")
            .expect("an answer");
        stream_lat.push(t0.elapsed().as_secs_f64() * 1e6);
        if r.worlds.iter().any(|w| w.game_over) {
            break; // short halves make this rare; the percentiles use what was played
        }
    }
    drop(tx);
    let stream_p50 = percentile(&mut stream_lat, 0.5);
    let dm_lat = dm_env_rpc_latencies(&addr.to_string(), steps).await;
    let dm_p50 = percentile(&mut dm_lat.clone(), 0.5);
    let dm_overhead = dm_p50 - inproc_p50;
    eprintln!(
        "dm_env_rpc Process stream, 1 world: p50 {dm_p50:.0} µs ({} decisions), overhead {dm_overhead:.0} µs",
        dm_lat.len()
    );
    let (unary_overhead, stream_overhead) = (p50 - inproc_p50, stream_p50 - inproc_p50);
    eprintln!(
        "Play stream, 1 world: p50 {stream_p50:.0} µs ({} decisions); overhead over in process: unary {unary_overhead:.0} µs, stream {stream_overhead:.0} µs",
        stream_lat.len()
    );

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
            let mut c = match SoccerClient::connect(format!("http://{addr}")).await {
                Ok(c) => c,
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
                    token: tok,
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
        "{{\"step_p50_us\": {p50:.0}, \"step_p99_us\": {p99:.0}, \"inprocess_step_p50_us\": {inproc_p50:.0}, \"inprocess_p50_us\": {inproc_p50:.0}, \"stream_p50_us\": {stream_p50:.0}, \"unary_overhead_us\": {unary_overhead:.0}, \"stream_overhead_us\": {stream_overhead:.0}, \"dm_env_rpc_p50_us\": {dm_p50:.0}, \"dm_env_rpc_overhead_us\": {dm_overhead:.0}, \"batched_ratio\": {ratio:.3}, \"grpc_frames_per_s\": {grpc_fps:.0}, \"inprocess_frames_per_s\": {local_fps:.0}, \"concurrent_clients_errors\": {errors}, \"concurrent_steps_per_s\": {:.0}}}",
        (clients * per) as f64 / conc_s
    )
}
