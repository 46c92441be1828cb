//! Generates the soccer.v1 and dm_env_rpc.v1 code with protox (pure Rust): no system protoc
//! needed. Also writes each protocol's file descriptor set for gRPC server reflection.

use prost::Message;

const SOCCER: &str = "soccer/v1/soccer.proto";
const DM_ENV_RPC: &str = "dm_env_rpc/v1/dm_env_rpc.proto";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for f in [SOCCER, DM_ENV_RPC, "google/rpc/status.proto"] {
        println!("cargo:rerun-if-changed={f}");
    }
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("soccer_descriptor.bin"),
        protox::compile([SOCCER], ["."])?.encode_to_vec(),
    )?;
    std::fs::write(
        out.join("dm_env_rpc_descriptor.bin"),
        protox::compile([DM_ENV_RPC], ["."])?.encode_to_vec(),
    )?;
    let fds = protox::compile([SOCCER, DM_ENV_RPC], ["."])?;
    tonic_prost_build::configure().compile_fds(fds)?;
    Ok(())
}
