//! The soccer.v1 protocol: messages and the gRPC service, generated from
//! `proto/soccer/v1/soccer.proto`.

#[allow(clippy::all, missing_docs)]
pub mod v1 {
    tonic::include_proto!("soccer.v1");

    /// The encoded file descriptor set (gRPC server reflection).
    pub const FILE_DESCRIPTOR_SET: &[u8] =
        include_bytes!(concat!(env!("OUT_DIR"), "/soccer_descriptor.bin"));
}
