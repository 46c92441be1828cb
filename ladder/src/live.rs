//! Live agents: an entrant that keeps a connection to the ladder (`GET /api/live/seat`, a long
//! poll) is seated in a match by the seat it gets back: the env server's address, the match,
//! its team and the join token, which it plays through soccer.v1 or dm_env_rpc in any language.
//! The scheduler seats only agents waiting on a poll now.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Duration;

use serde::Serialize;
use tokio::sync::Notify;

/// Where a live agent plays its next match.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeatOffer {
    pub ladder_match: i64,
    /// host:port of the env server (soccer.v1 and dm_env_rpc on one port).
    pub server: String,
    /// The server's match id (dm_env_rpc: the world to join).
    pub match_id: String,
    pub team: String,
    pub token: String,
    pub minutes: f64,
}

#[derive(Debug, Default)]
struct Slot {
    /// Polls waiting now.
    waiting: u32,
    seat: Option<SeatOffer>,
}

#[derive(Debug, Default)]
pub struct LiveHub {
    slots: Mutex<HashMap<i64, Slot>>,
    changed: Notify,
}

impl LiveHub {
    fn with<R>(&self, f: impl FnOnce(&mut HashMap<i64, Slot>) -> R) -> R {
        let mut g = match self.slots.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        f(&mut g)
    }

    /// Waits up to `wait` for a seat for `entrant`.
    pub async fn poll(&self, entrant: i64, wait: Duration) -> Option<SeatOffer> {
        let deadline = tokio::time::Instant::now() + wait;
        self.with(|s| s.entry(entrant).or_default().waiting += 1);
        let seat = loop {
            let notified = self.changed.notified();
            if let Some(seat) = self.with(|s| s.entry(entrant).or_default().seat.take()) {
                break Some(seat);
            }
            if tokio::time::timeout_at(deadline, notified).await.is_err() {
                break self.with(|s| s.entry(entrant).or_default().seat.take());
            }
        };
        self.with(|s| {
            let slot = s.entry(entrant).or_default();
            slot.waiting = slot.waiting.saturating_sub(1);
        });
        seat
    }

    /// Whether `entrant` is waiting on a poll now.
    pub fn waiting(&self, entrant: i64) -> bool {
        self.with(|s| s.get(&entrant).is_some_and(|x| x.waiting > 0))
    }

    /// Hands `entrant` its seat (its next poll, or the one waiting, returns it).
    pub fn offer(&self, entrant: i64, seat: SeatOffer) {
        self.with(|s| s.entry(entrant).or_default().seat = Some(seat));
        self.changed.notify_waiters();
    }

    /// Takes back a seat not picked up (the match is over).
    pub fn withdraw(&self, entrant: i64, ladder_match: i64) {
        self.with(|s| {
            if let Some(slot) = s.get_mut(&entrant) {
                if slot
                    .seat
                    .as_ref()
                    .is_some_and(|x| x.ladder_match == ladder_match)
                {
                    slot.seat = None;
                }
            }
        });
    }
}
