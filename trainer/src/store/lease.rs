//! A run folder's lease: the fence that keeps two attempts at one run from writing into it
//! (docs/cluster.md, "Fencing"). An attempt takes the lease when it starts: it reads the
//! folder's `lease.json`, writes the next epoch with its own attempt id (a unique temporary
//! file, fsynced, renamed over the old one, the folder fsynced), and from then on checks,
//! before every checkpoint, metrics line, policy snapshot, plot and `done` marker, that the
//! folder's lease is still its own. An attempt whose lease another took (a frozen node's
//! trainer that comes back after the run was retried elsewhere, a resubmitted job beside the
//! old one) gets [`Error::LeaseLost`] at its next write and stops without writing.
//!
//! What it cannot close: a check and the write after it are two steps, so an attempt frozen
//! exactly between them (a few system calls) writes once more when it thaws; the checkpoint's
//! renames are checked right before they happen (`checkpoint::save_fenced`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, IoContext};

/// The lease's file in a run folder.
pub const LEASE_FILE: &str = "lease.json";

/// The environment variable a supervisor sets to name the attempt (e.g. its task id); the
/// default is `host-pid-nanoseconds`.
pub const ATTEMPT_ENV: &str = "TRAINER_ATTEMPT";

/// The trainer's exit status when it stopped on a lost lease (EX_TEMPFAIL), apart from its
/// failures: a supervisor does not retry it, a newer attempt owns the run.
pub const EXIT_LEASE_LOST: i32 = 75;

/// Longest attempt id accepted (a name, not a payload).
const MAX_ATTEMPT: usize = 200;

/// What `lease.json` holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LeaseRecord {
    /// One more than the lease before it: the newest attempt has the highest.
    pub epoch: u64,
    /// Who holds it.
    pub attempt: String,
    pub host: String,
    pub pid: u32,
}

/// The lease this process holds on a run folder.
#[derive(Debug, Clone)]
pub struct Lease {
    path: PathBuf,
    held: LeaseRecord,
}

/// This attempt's id: `$TRAINER_ATTEMPT` when set (printable, at most 200 bytes), else
/// `host-pid-nanoseconds`.
pub fn attempt_id() -> crate::Result<String> {
    if let Ok(v) = std::env::var(ATTEMPT_ENV) {
        if v.is_empty() || v.len() > MAX_ATTEMPT || v.chars().any(|c| c.is_control()) {
            return Err(Error::Unsupported(format!(
                "{ATTEMPT_ENV} must be 1 to {MAX_ATTEMPT} printable characters"
            )));
        }
        return Ok(v);
    }
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    Ok(format!("{}-{}-{nanos}", host(), std::process::id()))
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "host".into())
}

/// The lease of run folder `dir` now (`None` before the first attempt).
pub fn current(dir: &Path) -> crate::Result<Option<LeaseRecord>> {
    let path = dir.join(LEASE_FILE);
    match std::fs::read(&path) {
        Ok(bytes) => serde_json::from_slice(&bytes).map(Some).map_err(|e| {
            Error::corrupt(
                format!("{} (remove it to start a new lease)", path.display()),
                e,
            )
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e).io("reading", &path),
    }
}

impl Lease {
    /// Takes the lease of run folder `dir` for `attempt`: the folder's epoch plus one,
    /// written atomically. Any older attempt loses it at its next write.
    pub fn take(dir: &Path, attempt: &str) -> crate::Result<Lease> {
        std::fs::create_dir_all(dir).io("creating", dir)?;
        let epoch = current(dir)?.map_or(0, |r| r.epoch) + 1;
        let held = LeaseRecord {
            epoch,
            attempt: attempt.to_string(),
            host: host(),
            pid: std::process::id(),
        };
        let path = dir.join(LEASE_FILE);
        // a temporary file of this process' own: two attempts taking the lease at once never
        // write into one file; the rename that lands last wins, and the other loses at its
        // first check
        let tmp = dir.join(format!(".{LEASE_FILE}.{}.{epoch}.tmp", std::process::id()));
        {
            use std::io::Write;
            let mut f = std::fs::File::create(&tmp).io("creating", &tmp)?;
            f.write_all(serde_json::to_string_pretty(&held)?.as_bytes())
                .and_then(|_| f.sync_all())
                .io("writing", &tmp)?;
        }
        std::fs::rename(&tmp, &path).io(format!("renaming {} to", tmp.display()), &path)?;
        #[cfg(unix)]
        std::fs::File::open(dir)
            .and_then(|f| f.sync_all())
            .io("syncing", dir)?;
        let lease = Lease { path, held };
        lease.check()?;
        Ok(lease)
    }

    /// Ok while the folder's lease is still this one; [`Error::LeaseLost`] once another
    /// attempt has taken it (or the file is gone or unreadable: never write on a doubt).
    pub fn check(&self) -> crate::Result<()> {
        let dir = self.path.parent().unwrap_or(Path::new("."));
        let now = current(dir).ok().flatten();
        if now.as_ref() == Some(&self.held) {
            return Ok(());
        }
        Err(Error::LeaseLost {
            path: self.path.clone(),
            epoch: self.held.epoch,
            attempt: self.held.attempt.clone(),
            now: match now {
                Some(r) => format!(
                    "epoch {} of attempt {} ({} pid {})",
                    r.epoch, r.attempt, r.host, r.pid
                ),
                None => "gone or unreadable".into(),
            },
        })
    }

    /// The epoch this attempt holds.
    pub fn epoch(&self) -> u64 {
        self.held.epoch
    }

    /// The attempt id this lease was taken for.
    pub fn attempt(&self) -> &str {
        &self.held.attempt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("lease-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn each_attempt_takes_the_next_epoch_and_the_older_one_loses_it() {
        let d = tmp("epochs");
        let a = Lease::take(&d, "a").expect("a takes it");
        assert_eq!(a.epoch(), 1);
        a.check().expect("a holds it");
        let b = Lease::take(&d, "b").expect("b takes it");
        assert_eq!(b.epoch(), 2);
        b.check().expect("b holds it");
        match a.check() {
            Err(Error::LeaseLost { epoch, now, .. }) => {
                assert_eq!(epoch, 1);
                assert!(now.contains("epoch 2 of attempt b"), "{now}");
            }
            other => panic!("a still writes: {other:?}"),
        }
        // the same id again is a new attempt all the same: the epoch tells them apart
        let a2 = Lease::take(&d, "b").expect("takes it");
        assert_eq!(a2.epoch(), 3);
        assert!(b.check().is_err(), "an older epoch of the same id lost it");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_lease_file_gone_or_corrupt_is_a_lost_lease_and_a_corrupt_one_is_named() {
        let d = tmp("corrupt");
        let a = Lease::take(&d, "a").expect("takes it");
        std::fs::remove_file(d.join(LEASE_FILE)).expect("removes");
        assert!(matches!(a.check(), Err(Error::LeaseLost { .. })));
        std::fs::write(d.join(LEASE_FILE), b"{ torn").expect("writes");
        assert!(matches!(a.check(), Err(Error::LeaseLost { .. })));
        let e = Lease::take(&d, "b").expect_err("refused");
        assert!(e.to_string().contains(LEASE_FILE), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn no_temporary_file_is_left_behind() {
        let d = tmp("clean");
        for k in 0..3 {
            Lease::take(&d, &format!("a{k}")).expect("takes it");
        }
        let names: Vec<_> = std::fs::read_dir(&d)
            .expect("lists")
            .map(|e| e.expect("entry").file_name().into_string().expect("utf-8"))
            .collect();
        assert_eq!(names, vec![LEASE_FILE.to_string()]);
        assert_eq!(current(&d).expect("reads").expect("held").epoch, 3);
        let _ = std::fs::remove_dir_all(&d);
    }
}
