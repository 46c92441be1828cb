//! `ladder`: the open ladder's server (docs/ladder.md). Serves the HTTP API and the web pages,
//! schedules and plays rated matches, keeps everything in SQLite (default) or PostgreSQL.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::Parser;
use ladder::store::Store;
use ladder::{hash_token, new_token, Config, Ladder};
use soccer_world::WorldConfig;

#[derive(Debug, Parser)]
#[command(
    name = "ladder",
    version,
    about = "An open robot-soccer ladder: rated matches around the clock, a leaderboard with replays"
)]
struct Args {
    /// Where the HTTP API and the pages listen.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: SocketAddr,
    /// The database: a SQLite file (created when missing) or a postgres://... URL.
    #[arg(long, default_value = "ladder.sqlite")]
    db: String,
    /// Uploaded policies and replays.
    #[arg(long, default_value = "ladder-data")]
    data: PathBuf,
    /// Minutes of a game (two halves).
    #[arg(long, default_value_t = 10.0)]
    minutes: f32,
    /// Matches played at once.
    #[arg(long, default_value_t = 1)]
    workers: usize,
    /// Every match's seed derives from this one and the match's number.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// A world config (TOML, as `eval match --world`) instead of the default world.
    #[arg(long)]
    world: Option<PathBuf>,
    /// The env server live agents play on (host:port); without it the ladder runs its own.
    #[arg(long)]
    server: Option<String>,
    /// Where the embedded env server listens (soccer.v1 and dm_env_rpc).
    #[arg(long, default_value = "127.0.0.1:0")]
    env_bind: SocketAddr,
    /// Seconds the embedded env server waits for a seated live agent's first step.
    #[arg(long, default_value_t = 20)]
    join_timeout_s: u64,
    /// Milliseconds the embedded env server waits for a live agent's decision before it plays
    /// "stop" for it (the lockstep deadline).
    #[arg(long, default_value_t = 1000)]
    deadline_ms: u64,
    /// The env server's address as live agents reach it (HOST:PORT), handed out in their
    /// seats; needed when the env server listens on an unspecified address (0.0.0.0).
    #[arg(long)]
    public_addr: Option<String>,
    /// A match with a live side is given up after this many times its game's length (plus the
    /// join timeout): the slower side forfeits.
    #[arg(long, default_value_t = 3.0)]
    wall_factor: f64,
    /// A live side late on more than this share of a match's decisions (after 40) forfeits.
    #[arg(long, default_value_t = 0.25)]
    max_late_share: f64,
    /// The admin token (removals); default: $LADDER_ADMIN_TOKEN, else a new one, printed.
    #[arg(long)]
    admin_token: Option<String>,
    /// Built-in teams on the ladder (comma-separated: scripted, random, idle; "" for none).
    #[arg(long, default_value = "scripted,random")]
    builtins: String,
    /// A policy folder to enter under a name, NAME=DIR (repeatable; kept when the name exists).
    #[arg(long = "policy", value_name = "NAME=DIR")]
    policies: Vec<String>,
    /// The largest upload accepted, in MiB.
    #[arg(long, default_value_t = 16)]
    max_upload_mib: usize,
    /// Uploads validated at once (another is answered 503 while they run).
    #[arg(long, default_value_t = 2)]
    max_validations: usize,
    /// Seconds between two accepted uploads of one entrant.
    #[arg(long, default_value_t = 60)]
    upload_every_s: u64,
    #[arg(long, default_value_t = 256)]
    max_entrants: usize,
    /// Requests one client address may make a minute.
    #[arg(long, default_value_t = 1200)]
    requests_per_minute: u32,
    /// Stop scheduling once every pair of active entrants has met this many times.
    #[arg(long)]
    until_met: Option<u32>,
    /// Stop scheduling after this many finished matches.
    #[arg(long)]
    max_matches: Option<u64>,
    /// Exit once the stopping condition holds (else keep serving the pages).
    #[arg(long)]
    exit_when_done: bool,
}

fn db_url(db: &str) -> String {
    if db.starts_with("postgres://") || db.starts_with("postgresql://") || db.starts_with("sqlite:")
    {
        db.to_string()
    } else {
        format!("sqlite://{db}?mode=rwc")
    }
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let a = Args::parse();
    let world = match &a.world {
        None => WorldConfig::default(),
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("--world {}", p.display()))?;
            WorldConfig::from_toml(&text)
                .map_err(|e| anyhow::anyhow!("--world {}: {e}", p.display()))?
        }
    };
    anyhow::ensure!(
        a.minutes > 0.0 && a.minutes.is_finite(),
        "--minutes must be positive"
    );
    let admin = match a
        .admin_token
        .clone()
        .or_else(|| std::env::var("LADDER_ADMIN_TOKEN").ok())
    {
        Some(t) => t,
        None => {
            let t = new_token();
            println!("admin token: {t}");
            t
        }
    };
    anyhow::ensure!(
        !admin.trim().is_empty(),
        "the admin token (--admin-token or $LADDER_ADMIN_TOKEN) is empty: an empty one would \
         let anyone remove entrants"
    );
    std::fs::create_dir_all(&a.data).with_context(|| format!("--data {}", a.data.display()))?;
    let store = Store::open(&db_url(&a.db))
        .await
        .with_context(|| format!("opening the database {}", a.db))?;

    // live agents play on the given env server or on one this process runs
    let server = match &a.server {
        Some(s) => s.clone(),
        None => {
            let listener = tokio::net::TcpListener::bind(a.env_bind)
                .await
                .with_context(|| format!("--env-bind {}", a.env_bind))?;
            let mut addr = listener.local_addr()?;
            anyhow::ensure!(
                !addr.ip().is_unspecified() || a.public_addr.is_some(),
                "--env-bind {addr} listens on every address: name the one live agents reach \
                 with --public-addr HOST:PORT"
            );
            if addr.ip().is_unspecified() {
                // this process reaches its own server on the loopback address
                addr.set_ip(std::net::Ipv4Addr::LOCALHOST.into());
            }
            let mut cfg = env_server::server::ServerConfig::default();
            cfg.limits.default_join_timeout = std::time::Duration::from_secs(a.join_timeout_s);
            cfg.limits.default_deadline = std::time::Duration::from_millis(a.deadline_ms.max(1));
            tokio::spawn(async move {
                if let Err(e) =
                    env_server::server::serve(listener, cfg, std::future::pending()).await
                {
                    tracing::error!(error = %e, "the embedded env server stopped");
                }
            });
            addr.to_string()
        }
    };
    println!("env server: {server}");
    let public = a.public_addr.clone().unwrap_or_else(|| server.clone());
    anyhow::ensure!(
        a.wall_factor >= 1.0 && a.wall_factor.is_finite(),
        "--wall-factor must be at least 1 (a match is at least as long as its game)"
    );
    anyhow::ensure!(
        (0.0..=1.0).contains(&a.max_late_share),
        "--max-late-share is a share of decisions, 0 to 1"
    );

    let cfg = Config {
        data: a.data.clone(),
        minutes: a.minutes,
        workers: a.workers,
        seed: a.seed,
        world,
        max_upload_bytes: a.max_upload_mib << 20,
        max_validations: a.max_validations,
        upload_every: std::time::Duration::from_secs(a.upload_every_s),
        max_entrants: a.max_entrants,
        requests_per_minute: a.requests_per_minute,
        admin_hash: hash_token(&admin),
        until_met: a.until_met,
        max_matches: a.max_matches,
        pairing: Default::default(),
        limits: ladder::arena::MatchLimits {
            wall_factor: a.wall_factor,
            late_share: a.max_late_share,
            min_decisions: 40,
            join_timeout: std::time::Duration::from_secs(a.join_timeout_s),
        },
        public_addr: public,
    };
    let ladder = Arc::new(Ladder::new(store, cfg, Some(server)));
    for b in a
        .builtins
        .split(',')
        .map(str::trim)
        .filter(|b| !b.is_empty())
    {
        anyhow::ensure!(
            ["scripted", "reference", "random", "idle"].contains(&b),
            "--builtins: {b:?} is not a built-in team (scripted, reference, random, idle)"
        );
        ladder.ensure_builtin(b).await?;
    }
    for p in &a.policies {
        let (name, dir) = p
            .split_once('=')
            .with_context(|| format!("--policy {p:?}: NAME=DIR wanted"))?;
        ladder
            .enter_policy(name, std::path::Path::new(dir))
            .await
            .with_context(|| format!("--policy {p}"))?;
    }

    ladder.recover().await?;
    let listener = tokio::net::TcpListener::bind(a.bind)
        .await
        .with_context(|| format!("--bind {}", a.bind))?;
    println!("ladder: http://{}", listener.local_addr()?);
    let app = ladder::api::router(ladder.clone());
    let mut done = ladder.done.subscribe();
    let exit_when_done = a.exit_when_done;
    let sched = tokio::spawn(ladder.clone().supervise());
    let shutdown = async move {
        let finished = async {
            while !*done.borrow() {
                if done.changed().await.is_err() {
                    std::future::pending::<()>().await;
                }
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = async { if exit_when_done { finished.await } else { std::future::pending().await } } => {}
        }
    };
    axum::serve(
        listener,
        app.into_make_service_with_connect_info::<SocketAddr>(),
    )
    .with_graceful_shutdown(shutdown)
    .await?;
    if sched.is_finished() {
        sched.await?;
    }
    Ok(())
}
