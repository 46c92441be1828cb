//! What a run keeps on disk: checkpoints (written atomically, resumable) and policy snapshots.

pub mod checkpoint;
pub mod policy;
