//! The ladder's storage: entrants, matches and rating history in SQLite (a file, the default)
//! or PostgreSQL (`--db postgres://...`), one query layer for both (sqlx's `Any` driver), the
//! schema versioned by numbered migrations (`ladder/migrations/`). A finished match, both
//! ratings and the history rows are written in one transaction, so a result counts once or
//! not at all.

use std::collections::HashMap;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::Serialize;
use sqlx::any::{AnyPoolOptions, AnyRow};
use sqlx::{AnyPool, Row};

use crate::glicko::{self, Rating};

/// The schema, one migration a version (applied in order, each in its own transaction).
const MIGRATIONS: &[&str] = &[include_str!("../migrations/0001_init.sql")];

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database: {0}")]
    Db(#[from] sqlx::Error),
    #[error("the name {0:?} is taken")]
    NameTaken(String),
    #[error("no entrant {0}")]
    NoEntrant(i64),
    #[error("no match {0}")]
    NoMatch(i64),
    #[error("match {id} is {state}, not running: its result is not recorded again")]
    NotRunning { id: i64, state: String },
    #[error("the database {url} has schema version {found}; this build knows up to {known}")]
    TooNew { url: String, found: i64, known: i64 },
    #[error("the database is busy: {0}")]
    Busy(String),
}

/// Whether `e` is a unique or primary-key constraint's refusal.
fn unique_violation(e: &sqlx::Error) -> bool {
    e.as_database_error()
        .is_some_and(|d| d.is_unique_violation())
}

pub type Result<T> = std::result::Result<T, StoreError>;

pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// An entrant and its record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Entrant {
    pub id: i64,
    pub name: String,
    /// `builtin`, `policy` or `live`.
    pub kind: String,
    /// The built-in team (`scripted`, `random`, `idle`) of a `builtin` entrant.
    pub builtin: Option<String>,
    /// Whether the scheduler may seat it (a policy once uploaded, not removed).
    pub active: bool,
    pub removed: bool,
    pub created_ms: i64,
    pub rating: f64,
    pub rd: f64,
    pub volatility: f64,
    pub games: i64,
    pub wins: i64,
    pub draws: i64,
    pub losses: i64,
    pub goals_for: i64,
    pub goals_against: i64,
    pub home_games: i64,
}

impl Entrant {
    pub fn glicko(&self) -> Rating {
        Rating {
            rating: self.rating,
            rd: self.rd,
            volatility: self.volatility,
        }
    }

    /// Goals for over all goals (0.5 when none fell), the paper's score-concede rate.
    pub fn score_concede_rate(&self) -> f64 {
        let all = self.goals_for + self.goals_against;
        if all == 0 {
            0.5
        } else {
            self.goals_for as f64 / all as f64
        }
    }

    fn from_row(r: &AnyRow) -> Result<Entrant> {
        Ok(Entrant {
            id: r.try_get("id")?,
            name: r.try_get("name")?,
            kind: r.try_get("kind")?,
            builtin: r.try_get("builtin")?,
            active: r.try_get::<i64, _>("active")? != 0,
            removed: r.try_get::<i64, _>("removed")? != 0,
            created_ms: r.try_get("created_ms")?,
            rating: r.try_get("rating")?,
            rd: r.try_get("rd")?,
            volatility: r.try_get("volatility")?,
            games: r.try_get("games")?,
            wins: r.try_get("wins")?,
            draws: r.try_get("draws")?,
            losses: r.try_get("losses")?,
            goals_for: r.try_get("goals_for")?,
            goals_against: r.try_get("goals_against")?,
            home_games: r.try_get("home_games")?,
        })
    }
}

/// One match (one full game): queued, running, done or void.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Match {
    pub id: i64,
    pub home: i64,
    pub away: i64,
    pub state: String,
    pub seed: i64,
    pub minutes: f64,
    pub created_ms: i64,
    pub started_ms: Option<i64>,
    pub finished_ms: Option<i64>,
    pub home_goals: Option<i64>,
    pub away_goals: Option<i64>,
    /// `home` or `away`: that side forfeited (did not play).
    pub forfeit: Option<String>,
    /// The replay's file name in the ladder's data folder.
    pub replay: Option<String>,
    pub note: Option<String>,
    /// The void match this one replays.
    pub replaces: Option<i64>,
}

impl Match {
    fn from_row(r: &AnyRow) -> Result<Match> {
        Ok(Match {
            id: r.try_get("id")?,
            home: r.try_get("home")?,
            away: r.try_get("away")?,
            state: r.try_get("state")?,
            seed: r.try_get("seed")?,
            minutes: r.try_get("minutes")?,
            created_ms: r.try_get("created_ms")?,
            started_ms: r.try_get("started_ms")?,
            finished_ms: r.try_get("finished_ms")?,
            home_goals: r.try_get("home_goals")?,
            away_goals: r.try_get("away_goals")?,
            forfeit: r.try_get("forfeit")?,
            replay: r.try_get("replay")?,
            note: r.try_get("note")?,
            replaces: r.try_get("replaces")?,
        })
    }

    /// The home side's score: 1 a win, 0.5 a draw, 0 a loss (a forfeit loses).
    pub fn home_score(&self) -> Option<f64> {
        match self.forfeit.as_deref() {
            Some("home") => return Some(0.0),
            Some(_) => return Some(1.0),
            None => {}
        }
        let (h, a) = (self.home_goals?, self.away_goals?);
        Some(match h.cmp(&a) {
            std::cmp::Ordering::Greater => 1.0,
            std::cmp::Ordering::Equal => 0.5,
            std::cmp::Ordering::Less => 0.0,
        })
    }
}

/// How a match ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub home_goals: u32,
    pub away_goals: u32,
    /// The side that forfeited (`home` / `away`), if one did.
    pub forfeit: Option<&'static str>,
    pub replay: Option<String>,
    pub note: Option<String>,
}

/// A point of an entrant's rating over time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HistoryPoint {
    pub match_id: i64,
    pub finished_ms: i64,
    pub rating: f64,
    pub rd: f64,
}

#[derive(Debug, Clone)]
pub struct Store {
    pool: AnyPool,
    pub url: String,
}

const ENTRANT_COLS: &str = "id, name, kind, builtin, active, removed, created_ms, rating, rd, \
     volatility, games, wins, draws, losses, goals_for, goals_against, home_games";
const MATCH_COLS: &str = "id, home, away, state, seed, minutes, created_ms, started_ms, \
     finished_ms, home_goals, away_goals, forfeit, replay, note, replaces";

impl Store {
    /// Opens (creating when missing) the database at `url` (`sqlite://FILE?mode=rwc`,
    /// `sqlite::memory:` or `postgres://...`) and brings its schema up to date.
    pub async fn open(url: &str) -> Result<Store> {
        sqlx::any::install_default_drivers();
        let sqlite = url.starts_with("sqlite:");
        // one connection for SQLite: it has one writer anyway, and no "database is locked"
        let pool = AnyPoolOptions::new()
            .max_connections(if sqlite { 1 } else { 4 })
            .connect(url)
            .await?;
        if sqlite {
            sqlx::query("PRAGMA foreign_keys = ON")
                .execute(&pool)
                .await?;
            sqlx::query("PRAGMA journal_mode = WAL")
                .fetch_optional(&pool)
                .await?;
        }
        let store = Store {
            pool,
            url: url.to_string(),
        };
        store.migrate().await?;
        Ok(store)
    }

    /// The connection pool (tests, maintenance).
    pub fn pool(&self) -> &AnyPool {
        &self.pool
    }

    /// The schema's version (0 before the first migration).
    pub async fn schema_version(&self) -> Result<i64> {
        let row = sqlx::query("SELECT COALESCE(MAX(version), 0) AS v FROM schema_version")
            .fetch_one(&self.pool)
            .await?;
        Ok(row.try_get("v")?)
    }

    async fn migrate(&self) -> Result<()> {
        sqlx::query("CREATE TABLE IF NOT EXISTS schema_version (version BIGINT NOT NULL)")
            .execute(&self.pool)
            .await?;
        let found = self.schema_version().await?;
        let known = MIGRATIONS.len() as i64;
        if found > known {
            return Err(StoreError::TooNew {
                url: self.url.clone(),
                found,
                known,
            });
        }
        for (i, sql) in MIGRATIONS.iter().enumerate().skip(found as usize) {
            let mut tx = self.pool.begin().await?;
            for stmt in statements(sql) {
                sqlx::query(&stmt).execute(&mut *tx).await?;
            }
            sqlx::query("INSERT INTO schema_version (version) VALUES ($1)")
                .bind(i as i64 + 1)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
        }
        Ok(())
    }

    /// Adds an entrant with a fresh rating; `token_hash` is what its token hashes to.
    pub async fn add_entrant(
        &self,
        name: &str,
        kind: &str,
        builtin: Option<&str>,
        token_hash: &str,
        active: bool,
    ) -> Result<Entrant> {
        // the database decides: the name is UNIQUE and the id the PRIMARY KEY, so of two
        // registrations racing (PostgreSQL runs them at once) one inserts and the other is
        // refused by the constraint: a taken name answers NameTaken, a taken id tries again
        for _ in 0..16 {
            match self
                .try_add_entrant(name, kind, builtin, token_hash, active)
                .await
            {
                Err(StoreError::Db(e)) if unique_violation(&e) => {
                    if self.entrant_by_name(name).await?.is_some() {
                        return Err(StoreError::NameTaken(name.to_string()));
                    }
                }
                r => return r,
            }
        }
        Err(StoreError::Busy(
            "registering: the id was taken 16 times in a row".into(),
        ))
    }

    async fn try_add_entrant(
        &self,
        name: &str,
        kind: &str,
        builtin: Option<&str>,
        token_hash: &str,
        active: bool,
    ) -> Result<Entrant> {
        let mut tx = self.pool.begin().await?;
        let taken = sqlx::query("SELECT id FROM entrants WHERE name = $1")
            .bind(name)
            .fetch_optional(&mut *tx)
            .await?;
        if taken.is_some() {
            return Err(StoreError::NameTaken(name.to_string()));
        }
        let id: i64 = sqlx::query("SELECT COALESCE(MAX(id), 0) AS m FROM entrants")
            .fetch_one(&mut *tx)
            .await?
            .try_get("m")?;
        let s = glicko::START;
        sqlx::query(
            "INSERT INTO entrants (id, name, kind, builtin, token_hash, active, removed, created_ms, \
             rating, rd, volatility, games, wins, draws, losses, goals_for, goals_against, home_games) \
             VALUES ($1, $2, $3, $4, $5, $6, 0, $7, $8, $9, $10, 0, 0, 0, 0, 0, 0, 0)",
        )
        .bind(id + 1)
        .bind(name)
        .bind(kind)
        .bind(builtin.map(str::to_string))
        .bind(token_hash)
        .bind(active as i64)
        .bind(now_ms())
        .bind(s.rating)
        .bind(s.rd)
        .bind(s.volatility)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        self.entrant(id + 1).await
    }

    pub async fn entrant(&self, id: i64) -> Result<Entrant> {
        let row = sqlx::query(&format!(
            "SELECT {ENTRANT_COLS} FROM entrants WHERE id = $1"
        ))
        .bind(id)
        .fetch_optional(&self.pool)
        .await?
        .ok_or(StoreError::NoEntrant(id))?;
        Entrant::from_row(&row)
    }

    pub async fn entrant_by_name(&self, name: &str) -> Result<Option<Entrant>> {
        let row = sqlx::query(&format!(
            "SELECT {ENTRANT_COLS} FROM entrants WHERE name = $1"
        ))
        .bind(name)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(Entrant::from_row).transpose()
    }

    /// The entrant whose token hashes to `hash`.
    pub async fn entrant_by_token(&self, hash: &str) -> Result<Option<Entrant>> {
        let row = sqlx::query(&format!(
            "SELECT {ENTRANT_COLS} FROM entrants WHERE token_hash = $1 AND removed = 0"
        ))
        .bind(hash)
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(Entrant::from_row).transpose()
    }

    /// Every entrant, removed ones too, by id.
    pub async fn entrants(&self) -> Result<Vec<Entrant>> {
        let rows = sqlx::query(&format!("SELECT {ENTRANT_COLS} FROM entrants ORDER BY id"))
            .fetch_all(&self.pool)
            .await?;
        rows.iter().map(Entrant::from_row).collect()
    }

    /// Replaces an entrant's token (its hash): the old token stops working at once.
    pub async fn set_token_hash(&self, id: i64, hash: &str) -> Result<()> {
        let n = sqlx::query("UPDATE entrants SET token_hash = $1 WHERE id = $2 AND removed = 0")
            .bind(hash)
            .bind(id)
            .execute(&self.pool)
            .await?
            .rows_affected();
        if n == 0 {
            return Err(StoreError::NoEntrant(id));
        }
        Ok(())
    }

    pub async fn set_active(&self, id: i64, active: bool) -> Result<()> {
        sqlx::query("UPDATE entrants SET active = $1 WHERE id = $2")
            .bind(active as i64)
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(())
    }

    /// Takes an entrant off the ladder: it is never seated again; its finished matches stay.
    pub async fn remove(&self, id: i64) -> Result<()> {
        let n = sqlx::query("UPDATE entrants SET removed = 1, active = 0 WHERE id = $1")
            .bind(id)
            .execute(&self.pool)
            .await?
            .rows_affected();
        if n == 0 {
            return Err(StoreError::NoEntrant(id));
        }
        sqlx::query(
            "UPDATE matches SET state = 'void', note = 'an entrant was removed' \
             WHERE state = 'queued' AND (home = $1 OR away = $1)",
        )
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// Queues a match; returns its id.
    pub async fn queue(
        &self,
        home: i64,
        away: i64,
        seed: u64,
        minutes: f64,
        replaces: Option<i64>,
    ) -> Result<i64> {
        let mut tx = self.pool.begin().await?;
        let id = insert_queued(&mut tx, home, away, seed as i64, minutes, replaces).await?;
        tx.commit().await?;
        Ok(id)
    }

    /// The oldest queued match, if any.
    pub async fn next_queued(&self) -> Result<Option<Match>> {
        let row = sqlx::query(&format!(
            "SELECT {MATCH_COLS} FROM matches WHERE state = 'queued' ORDER BY id LIMIT 1"
        ))
        .fetch_optional(&self.pool)
        .await?;
        row.as_ref().map(Match::from_row).transpose()
    }

    /// Marks a queued match running; false when it was not queued any more.
    pub async fn start(&self, id: i64) -> Result<bool> {
        let n = sqlx::query(
            "UPDATE matches SET state = 'running', started_ms = $1 WHERE id = $2 AND state = 'queued'",
        )
        .bind(now_ms())
        .bind(id)
        .execute(&self.pool)
        .await?
        .rows_affected();
        Ok(n == 1)
    }

    /// Records a running match's outcome, the two entrants' records and ratings and their
    /// history, in one transaction. A match not running (finished already, void) is refused.
    pub async fn finish(&self, id: i64, outcome: &Outcome) -> Result<Match> {
        let mut tx = self.pool.begin().await?;
        let row = sqlx::query(&format!("SELECT {MATCH_COLS} FROM matches WHERE id = $1"))
            .bind(id)
            .fetch_optional(&mut *tx)
            .await?
            .ok_or(StoreError::NoMatch(id))?;
        let m = Match::from_row(&row)?;
        if m.state != "running" {
            return Err(StoreError::NotRunning { id, state: m.state });
        }
        let t = now_ms();
        let (hg, ag) = match outcome.forfeit {
            Some(_) => (None, None),
            None => (
                Some(outcome.home_goals as i64),
                Some(outcome.away_goals as i64),
            ),
        };
        sqlx::query(
            "UPDATE matches SET state = 'done', finished_ms = $1, home_goals = $2, away_goals = $3, \
             forfeit = $4, replay = $5, note = $6 WHERE id = $7",
        )
        .bind(t)
        .bind(hg)
        .bind(ag)
        .bind(outcome.forfeit.map(str::to_string))
        .bind(outcome.replay.clone())
        .bind(outcome.note.clone())
        .bind(id)
        .execute(&mut *tx)
        .await?;
        let done = Match {
            state: "done".into(),
            finished_ms: Some(t),
            home_goals: hg,
            away_goals: ag,
            forfeit: outcome.forfeit.map(str::to_string),
            replay: outcome.replay.clone(),
            note: outcome.note.clone(),
            ..m
        };
        let load = |row: Option<AnyRow>, e: i64| -> Result<Entrant> {
            Entrant::from_row(&row.ok_or(StoreError::NoEntrant(e))?)
        };
        let q = format!("SELECT {ENTRANT_COLS} FROM entrants WHERE id = $1");
        let home = load(
            sqlx::query(&q)
                .bind(m.home)
                .fetch_optional(&mut *tx)
                .await?,
            m.home,
        )?;
        let away = load(
            sqlx::query(&q)
                .bind(m.away)
                .fetch_optional(&mut *tx)
                .await?,
            m.away,
        )?;
        let s = done.home_score().unwrap_or(0.5);
        let (rh, ra) = glicko::after_game(&home.glicko(), &away.glicko(), s);
        for (e, r, score, gf, ga, at_home) in [
            (&home, rh, s, hg, ag, 1i64),
            (&away, ra, 1.0 - s, ag, hg, 0i64),
        ] {
            sqlx::query(
                "UPDATE entrants SET rating = $1, rd = $2, volatility = $3, games = games + 1, \
                 wins = wins + $4, draws = draws + $5, losses = losses + $6, \
                 goals_for = goals_for + $7, goals_against = goals_against + $8, \
                 home_games = home_games + $9 WHERE id = $10",
            )
            .bind(r.rating)
            .bind(r.rd)
            .bind(r.volatility)
            .bind((score == 1.0) as i64)
            .bind((score == 0.5) as i64)
            .bind((score == 0.0) as i64)
            .bind(gf.unwrap_or(0))
            .bind(ga.unwrap_or(0))
            .bind(at_home)
            .bind(e.id)
            .execute(&mut *tx)
            .await?;
            sqlx::query(
                "INSERT INTO rating_history (match_id, entrant, finished_ms, rating, rd) \
                 VALUES ($1, $2, $3, $4, $5)",
            )
            .bind(id)
            .bind(e.id)
            .bind(t)
            .bind(r.rating)
            .bind(r.rd)
            .execute(&mut *tx)
            .await?;
        }
        tx.commit().await?;
        Ok(done)
    }

    /// Gives up a running match without a result (an error, not a forfeit): it is void and
    /// rates nobody.
    pub async fn void(&self, id: i64, note: &str) -> Result<()> {
        sqlx::query(
            "UPDATE matches SET state = 'void', finished_ms = $1, note = $2 \
             WHERE id = $3 AND state IN ('running', 'queued')",
        )
        .bind(now_ms())
        .bind(note)
        .bind(id)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    /// After a restart: every match left running is void and queued again (same sides, same
    /// seed), in one transaction. Returns the void ones.
    pub async fn void_unfinished(&self) -> Result<Vec<Match>> {
        let mut tx = self.pool.begin().await?;
        let rows = sqlx::query(&format!(
            "SELECT {MATCH_COLS} FROM matches WHERE state = 'running' ORDER BY id"
        ))
        .fetch_all(&mut *tx)
        .await?;
        let running: Vec<Match> = rows.iter().map(Match::from_row).collect::<Result<_>>()?;
        for m in &running {
            sqlx::query(
                "UPDATE matches SET state = 'void', finished_ms = $1, \
                 note = 'the ladder stopped during the match; it is played again' WHERE id = $2",
            )
            .bind(now_ms())
            .bind(m.id)
            .execute(&mut *tx)
            .await?;
            insert_queued(&mut tx, m.home, m.away, m.seed, m.minutes, Some(m.id)).await?;
        }
        tx.commit().await?;
        Ok(running)
    }

    pub async fn get_match(&self, id: i64) -> Result<Match> {
        let row = sqlx::query(&format!("SELECT {MATCH_COLS} FROM matches WHERE id = $1"))
            .bind(id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or(StoreError::NoMatch(id))?;
        Match::from_row(&row)
    }

    /// The latest `limit` matches (of `entrant` when given), newest first.
    pub async fn matches(&self, entrant: Option<i64>, limit: i64) -> Result<Vec<Match>> {
        let rows = match entrant {
            Some(e) => {
                sqlx::query(&format!(
                    "SELECT {MATCH_COLS} FROM matches WHERE home = $1 OR away = $1 \
                     ORDER BY id DESC LIMIT $2"
                ))
                .bind(e)
                .bind(limit)
                .fetch_all(&self.pool)
                .await?
            }
            None => {
                sqlx::query(&format!(
                    "SELECT {MATCH_COLS} FROM matches ORDER BY id DESC LIMIT $1"
                ))
                .bind(limit)
                .fetch_all(&self.pool)
                .await?
            }
        };
        rows.iter().map(Match::from_row).collect()
    }

    /// Every finished match, oldest first.
    pub async fn finished(&self) -> Result<Vec<Match>> {
        let rows = sqlx::query(&format!(
            "SELECT {MATCH_COLS} FROM matches WHERE state = 'done' ORDER BY id"
        ))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(Match::from_row).collect()
    }

    /// Finished matches by (home, away).
    pub async fn meetings(&self) -> Result<HashMap<(i64, i64), u32>> {
        let mut m = HashMap::new();
        for x in self.finished().await? {
            *m.entry((x.home, x.away)).or_insert(0) += 1;
        }
        Ok(m)
    }

    /// An entrant's rating after each of its finished matches.
    pub async fn history(&self, entrant: i64) -> Result<Vec<HistoryPoint>> {
        let rows = sqlx::query(
            "SELECT match_id, finished_ms, rating, rd FROM rating_history WHERE entrant = $1 \
             ORDER BY match_id",
        )
        .bind(entrant)
        .fetch_all(&self.pool)
        .await?;
        rows.iter()
            .map(|r| {
                Ok(HistoryPoint {
                    match_id: r.try_get("match_id")?,
                    finished_ms: r.try_get("finished_ms")?,
                    rating: r.try_get("rating")?,
                    rd: r.try_get("rd")?,
                })
            })
            .collect()
    }
}

/// Queues a match inside `tx` under the next free id; returns the id.
async fn insert_queued(
    tx: &mut sqlx::Transaction<'_, sqlx::Any>,
    home: i64,
    away: i64,
    seed: i64,
    minutes: f64,
    replaces: Option<i64>,
) -> Result<i64> {
    let id: i64 = sqlx::query("SELECT COALESCE(MAX(id), 0) AS m FROM matches")
        .fetch_one(&mut **tx)
        .await?
        .try_get("m")?;
    sqlx::query(
        "INSERT INTO matches (id, home, away, state, seed, minutes, created_ms, replaces) \
         VALUES ($1, $2, $3, 'queued', $4, $5, $6, $7)",
    )
    .bind(id + 1)
    .bind(home)
    .bind(away)
    .bind(seed)
    .bind(minutes)
    .bind(now_ms())
    .bind(replaces)
    .execute(&mut **tx)
    .await?;
    Ok(id + 1)
}

/// The statements of a migration file (split at `;` ending a line; comments dropped).
fn statements(sql: &str) -> Vec<String> {
    let body: String = sql
        .lines()
        .filter(|l| !l.trim_start().starts_with("--"))
        .collect::<Vec<_>>()
        .join("\n");
    body.split(';')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect()
}
