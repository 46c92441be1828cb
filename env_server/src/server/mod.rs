//! The gRPC server around the world: soccer.v1 and dm_env_rpc.v1 over one match registry, its
//! limits, authentication, health checking, reflection and graceful shutdown.

pub mod dm_env_rpc;
pub mod error;
pub mod lockstep;
pub mod matches;
pub mod seal;
pub mod service;
pub mod spec;

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use soccer_proto::dm_env_rpc::v1::environment_server::EnvironmentServer;
use soccer_proto::io::CoalescedIo;
use soccer_proto::v1::soccer_server::SoccerServer;
use tokio::net::TcpListener;
use tonic::service::interceptor::InterceptedService;
use tonic::{Request, Status};

pub use dm_env_rpc::DmEnvService;
pub use error::StartError;
pub use matches::{Limits, Registry};
pub use seal::SnapshotKey;
pub use service::SoccerService;

/// How a server runs.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub limits: Limits,
    /// Every call must carry `authorization: Bearer <token>` when set.
    pub auth_token: Option<String>,
    pub max_message_bytes: usize,
    /// How often idle matches are looked for.
    pub reap_every: Duration,
    /// What snapshots are sealed with; `None` draws a key at start (snapshots only this server
    /// process accepts).
    pub snapshot_key: Option<SnapshotKey>,
    /// Test hook: a match created with this seed panics in its first decision (tests of panic
    /// containment). Never set by the `env_server` binary.
    pub panic_on_seed: Option<u64>,
    /// Accepted connections hold an answer's frames for one write (`soccer_proto::io`); false
    /// leaves them plain TCP streams (the benchmark's comparison). True in the binary.
    pub coalesce_writes: bool,
    /// The FMUs this server may serve as dm_env_rpc worlds, by name (`--fmu NAME=PATH`,
    /// docs/fmi.md); each is loaded at start, and one that fails stops the start.
    pub fmus: Vec<(String, std::path::PathBuf)>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            limits: Limits::default(),
            auth_token: None,
            max_message_bytes: 64 << 20,
            reap_every: Duration::from_secs(5),
            snapshot_key: None,
            panic_on_seed: None,
            coalesce_writes: true,
            fmus: Vec::new(),
        }
    }
}

fn check_auth(expected: &Option<String>, req: &Request<()>) -> Result<(), Status> {
    let Some(token) = expected else { return Ok(()) };
    let got = req
        .metadata()
        .get("authorization")
        .and_then(|v| v.to_str().ok());
    match got {
        Some(v) if v.strip_prefix("Bearer ") == Some(token.as_str()) => Ok(()),
        Some(_) => Err(Status::unauthenticated("wrong auth token")),
        None => Err(Status::unauthenticated(
            "this server needs `authorization: Bearer <token>` metadata",
        )),
    }
}

/// Serves soccer.v1 and dm_env_rpc.v1 (plus health and reflection) on `listener` until `shutdown` resolves.
pub async fn serve(
    listener: TcpListener,
    cfg: ServerConfig,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), StartError> {
    let catalog =
        crate::fmu_host::Catalog::load(&cfg.fmus).map_err(|e| StartError::Fmu(e.to_string()))?;
    let fmus = Arc::new(dm_env_rpc::fmu_world::FmuWorlds::new(catalog));
    let key = cfg.snapshot_key.clone().unwrap_or_else(SnapshotKey::random);
    let mut registry = Registry::new(cfg.limits.clone(), key);
    registry.panic_on_seed = cfg.panic_on_seed;
    let registry = Arc::new(registry);
    let reaper = {
        let registry = registry.clone();
        let every = cfg.reap_every;
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(every);
            loop {
                tick.tick().await;
                let n = registry.reap();
                if n > 0 {
                    tracing::info!(reaped = n, "idle matches closed");
                }
            }
        })
    };
    let soccer = SoccerServer::new(SoccerService {
        registry: registry.clone(),
    })
    .max_decoding_message_size(cfg.max_message_bytes)
    .max_encoding_message_size(cfg.max_message_bytes);
    let dm_env = EnvironmentServer::new(DmEnvService {
        registry: registry.clone(),
        fmus,
    })
    .max_decoding_message_size(cfg.max_message_bytes)
    .max_encoding_message_size(cfg.max_message_bytes);
    let (health_reporter, health) = tonic_health::server::health_reporter();
    health_reporter
        .set_serving::<SoccerServer<SoccerService>>()
        .await;
    health_reporter
        .set_serving::<EnvironmentServer<DmEnvService>>()
        .await;
    // both reflection versions: many tools (grpcurl, Python's grpcio-reflection) speak v1alpha
    let descriptors = [
        soccer_proto::v1::FILE_DESCRIPTOR_SET,
        soccer_proto::dm_env_rpc::v1::FILE_DESCRIPTOR_SET,
    ];
    let mut reflection = tonic_reflection::server::Builder::configure();
    let mut reflection_alpha = tonic_reflection::server::Builder::configure();
    for d in descriptors {
        reflection = reflection.register_encoded_file_descriptor_set(d);
        reflection_alpha = reflection_alpha.register_encoded_file_descriptor_set(d);
    }
    let reflection = reflection.build_v1()?;
    let reflection_alpha = reflection_alpha.build_v1alpha()?;
    // streams end when the server shuts down (a graceful shutdown waits for open streams)
    let shutdown = {
        let registry = registry.clone();
        async move {
            shutdown.await;
            registry.stop_streams();
        }
    };
    let auth = cfg.auth_token.clone();
    let coalesce = cfg.coalesce_writes;
    let interceptor = move |req: Request<()>| -> Result<Request<()>, Status> {
        check_auth(&auth, &req)?;
        Ok(req)
    };
    let result = tonic::transport::Server::builder()
        .add_service(InterceptedService::new(health, interceptor.clone()))
        .add_service(InterceptedService::new(reflection, interceptor.clone()))
        .add_service(InterceptedService::new(
            reflection_alpha,
            interceptor.clone(),
        ))
        .add_service(InterceptedService::new(soccer, interceptor.clone()))
        .add_service(InterceptedService::new(dm_env, interceptor))
        .serve_with_incoming_shutdown(
            // no Nagle: a Step is a small request that wants its answer at once; an answer's
            // frames leave in one write (soccer_proto::io)
            tokio_stream::StreamExt::map(
                tonic::transport::server::TcpIncoming::from(listener).with_nodelay(Some(true)),
                move |accepted| {
                    accepted.map(if coalesce {
                        CoalescedIo::server
                    } else {
                        CoalescedIo::plain
                    })
                },
            ),
            shutdown,
        )
        .await;
    reaper.abort();
    result?;
    Ok(())
}
