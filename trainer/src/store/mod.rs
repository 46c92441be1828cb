//! What a run keeps on disk: checkpoints (written atomically, resumable), policy snapshots, and
//! the lease that fences a run folder against a second writer.

pub mod checkpoint;
pub mod lease;
pub mod policy;
