//! Generates the soccer.v1 code with protox (pure Rust): no system protoc needed. Also writes
//! the file descriptor set for gRPC server reflection.

use prost::Message;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=soccer/v1/soccer.proto");
    let fds = protox::compile(["soccer/v1/soccer.proto"], ["."])?;
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("soccer_descriptor.bin"), fds.encode_to_vec())?;
    tonic_prost_build::configure().compile_fds(fds)?;
    Ok(())
}
