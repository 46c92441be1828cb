//! `env_server`: the soccer.v1 gRPC environment server.

use std::net::SocketAddr;
use std::time::Duration;

use clap::Parser;
use env_server::server::{serve, Limits, ServerConfig, SnapshotKey};

/// Robot soccer environment server (gRPC, soccer.v1).
#[derive(Parser, Debug)]
#[command(name = "env_server", version)]
struct Args {
    /// Address to listen on. Anything but loopback needs --auth-token (or --insecure).
    #[arg(long, default_value = "127.0.0.1:50051")]
    bind: SocketAddr,
    /// Require `authorization: Bearer <TOKEN>` on every call.
    #[arg(long)]
    auth_token: Option<String>,
    /// Allow a non-loopback address without --auth-token.
    #[arg(long)]
    insecure: bool,
    /// Most matches open at once.
    #[arg(long, default_value_t = 64)]
    max_matches: usize,
    /// Most worlds in one match.
    #[arg(long, default_value_t = 256)]
    max_worlds: usize,
    /// Close a match after this many seconds without a call.
    #[arg(long, default_value_t = 600)]
    idle_timeout_s: u64,
    /// Lockstep deadline in milliseconds for a late team (matches may set their own).
    #[arg(long, default_value_t = 1000)]
    deadline_ms: u64,
    /// Seconds a decision waits for a client team's first Step (an opponent still joining).
    #[arg(long, default_value_t = 60)]
    join_timeout_s: u64,
    /// Largest request or response in MiB.
    #[arg(long, default_value_t = 64)]
    max_message_mib: usize,
    /// Seal snapshots with the key in FILE (at least 16 bytes), so that the servers of one
    /// deployment accept each other's; by default a key is drawn at start and only this
    /// process accepts its snapshots.
    #[arg(long, value_name = "FILE")]
    snapshot_key: Option<std::path::PathBuf>,
    /// Allow dm_env_rpc clients to create worlds of the FMI 3.0 Co-Simulation FMU at PATH
    /// under NAME (CreateWorld setting `fmu`: NAME; docs/fmi.md). Repeatable.
    #[arg(long, value_name = "NAME=PATH", value_parser = env_server::fmu_host::parse_flag)]
    fmu: Vec<(String, std::path::PathBuf)>,
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
    tracing::info!("shutting down");
}

#[tokio::main]
async fn main() {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let args = Args::parse();
    if !args.bind.ip().is_loopback() && args.auth_token.is_none() && !args.insecure {
        eprintln!("error: binding {} (not loopback) needs --auth-token TOKEN, or --insecure to serve without one", args.bind);
        std::process::exit(2);
    }
    let snapshot_key = match &args.snapshot_key {
        Some(path) => match SnapshotKey::from_file(path) {
            Ok(k) => Some(k),
            Err(e) => {
                eprintln!("error: {e:#}");
                std::process::exit(2);
            }
        },
        None => None,
    };
    let cfg = ServerConfig {
        snapshot_key,
        limits: Limits {
            max_matches: args.max_matches,
            max_worlds: args.max_worlds,
            idle_timeout: Duration::from_secs(args.idle_timeout_s),
            default_deadline: Duration::from_millis(args.deadline_ms),
            default_join_timeout: Duration::from_secs(args.join_timeout_s),
        },
        auth_token: args.auth_token,
        max_message_bytes: args.max_message_mib << 20,
        fmus: args.fmu,
        ..ServerConfig::default()
    };
    let listener = match tokio::net::TcpListener::bind(args.bind).await {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: binding {}: {e}", args.bind);
            std::process::exit(1);
        }
    };
    let addr = listener.local_addr().unwrap_or(args.bind);
    tracing::info!(%addr, "soccer.v1 server listening");
    // on stdout too, for whoever started the server with port 0
    println!("soccer.v1 listening on {addr}");
    use std::io::Write;
    let _ = std::io::stdout().flush();
    if let Err(e) = serve(listener, cfg, shutdown_signal()).await {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
