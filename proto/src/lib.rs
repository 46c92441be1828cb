//! The server's protocols, generated from `proto/`: soccer.v1 (`proto/soccer/v1/soccer.proto`),
//! and DeepMind's dm_env_rpc.v1 (`proto/dm_env_rpc/v1/dm_env_rpc.proto`) with the
//! google.rpc.Status it carries errors in; and the channel this repo's Rust clients connect with.

pub mod channel;
pub mod convert;
pub mod io;

#[allow(clippy::all, missing_docs)]
pub mod v1 {
    tonic::include_proto!("soccer.v1");

    /// The encoded file descriptor set (gRPC server reflection).
    pub const FILE_DESCRIPTOR_SET: &[u8] =
        include_bytes!(concat!(env!("OUT_DIR"), "/soccer_descriptor.bin"));
}

/// dm_env_rpc.v1 (docs/dm_env_rpc.md).
#[allow(clippy::all, missing_docs)]
pub mod dm_env_rpc {
    pub mod v1 {
        tonic::include_proto!("dm_env_rpc.v1");

        /// The encoded file descriptor set (gRPC server reflection).
        pub const FILE_DESCRIPTOR_SET: &[u8] =
            include_bytes!(concat!(env!("OUT_DIR"), "/dm_env_rpc_descriptor.bin"));
    }
}

/// google.rpc (the Status dm_env_rpc.v1 answers a refused request with).
#[allow(clippy::all, missing_docs)]
pub mod google {
    pub mod rpc {
        tonic::include_proto!("google.rpc");
    }
}
