//! What the API answers and the pages show, built from the store: the standings, and an
//! entrant's record with its rating history and head-to-head table.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::store::{Entrant, HistoryPoint, Result, Store};

#[derive(Debug, Serialize)]
pub struct Standing {
    pub rank: usize,
    #[serde(flatten)]
    pub entrant: Entrant,
    pub score_concede_rate: f64,
}

/// Active entrants by rating, highest first.
pub async fn standings(store: &Store) -> Result<Vec<Standing>> {
    let mut es: Vec<Entrant> = store
        .entrants()
        .await?
        .into_iter()
        .filter(|e| !e.removed)
        .collect();
    es.sort_by(|a, b| b.rating.total_cmp(&a.rating).then(a.id.cmp(&b.id)));
    Ok(es
        .into_iter()
        .enumerate()
        .map(|(i, e)| Standing {
            rank: i + 1,
            score_concede_rate: e.score_concede_rate(),
            entrant: e,
        })
        .collect())
}

/// One opponent's record against an entrant.
#[derive(Debug, Default, Serialize)]
pub struct HeadToHead {
    pub opponent: i64,
    pub name: String,
    pub games: u32,
    pub wins: u32,
    pub draws: u32,
    pub losses: u32,
    pub goals_for: i64,
    pub goals_against: i64,
}

#[derive(Debug, Serialize)]
pub struct Detail {
    pub entrant: Entrant,
    pub history: Vec<HistoryPoint>,
    pub head_to_head: Vec<HeadToHead>,
    /// Set while the scheduler does not seat the entrant (forfeits or void matches of its
    /// doing in a row: docs/ladder.md, bounded matches).
    pub backoff: Option<BackOffView>,
}

/// An entrant's back-off as the API and its page show it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BackOffView {
    /// Forfeits or void matches of its doing in a row.
    pub strikes: u32,
    /// Unix ms until which it is not seated.
    pub until_ms: i64,
}

pub async fn detail(store: &Store, id: i64) -> Result<Detail> {
    let entrant = store.entrant(id).await?;
    let names: BTreeMap<i64, String> = store
        .entrants()
        .await?
        .into_iter()
        .map(|e| (e.id, e.name))
        .collect();
    let mut h2h: BTreeMap<i64, HeadToHead> = BTreeMap::new();
    for m in store.finished().await? {
        let (other, home) = if m.home == id {
            (m.away, true)
        } else if m.away == id {
            (m.home, false)
        } else {
            continue;
        };
        let r = h2h.entry(other).or_insert_with(|| HeadToHead {
            opponent: other,
            name: names.get(&other).cloned().unwrap_or_default(),
            ..Default::default()
        });
        let s = m.home_score().unwrap_or(0.5);
        let s = if home { s } else { 1.0 - s };
        r.games += 1;
        r.wins += (s == 1.0) as u32;
        r.draws += (s == 0.5) as u32;
        r.losses += (s == 0.0) as u32;
        let (gf, ga) = (m.home_goals.unwrap_or(0), m.away_goals.unwrap_or(0));
        let (gf, ga) = if home { (gf, ga) } else { (ga, gf) };
        r.goals_for += gf;
        r.goals_against += ga;
    }
    Ok(Detail {
        entrant,
        history: store.history(id).await?,
        head_to_head: h2h.into_values().collect(),
        backoff: None,
    })
}
