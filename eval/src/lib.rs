//! Evaluation: who plays (a checkpoint, a built-in team or a remote client, from a SPEC string),
//! matches, tournaments with Elo ratings, the paper's tables and plots, and replays.

pub mod aggregate;
pub mod claims;
pub mod curve;
pub mod error;
pub mod remote;
pub mod replay;
pub mod seeds_page;
pub mod tournament;

pub use error::{Error, Result};

use std::path::{Path, PathBuf};

use soccer_world::BuiltIn;
use trainer::{AgentSet, Policy, Summary};

/// One side of a match, as the command line names it.
#[derive(Debug, Clone, PartialEq)]
pub enum Spec {
    BuiltIn(BuiltIn),
    Checkpoint(PathBuf),
    /// A client that joins a team of a match on the server at this address.
    Remote(String),
}

impl Spec {
    /// `scripted`, `reference`, `random`, `idle`, `remote:ADDR`, or a checkpoint path (a run
    /// directory or its checkpoint/) or a policy snapshot (`RUN/policies/<windows>/`, a
    /// `policy/`).
    pub fn parse(s: &str) -> crate::Result<Spec> {
        Ok(match s {
            "scripted" => Spec::BuiltIn(BuiltIn::Scripted),
            "reference" => Spec::BuiltIn(BuiltIn::Reference),
            "random" => Spec::BuiltIn(BuiltIn::Random),
            "idle" => Spec::BuiltIn(BuiltIn::Idle),
            p if p.starts_with("remote:") => {
                let addr = &p["remote:".len()..];
                if addr.is_empty() {
                    return Err(Error::Spec {
                        spec: p.into(),
                        reason: "name the server, as in remote:127.0.0.1:50051".into(),
                    });
                }
                Spec::Remote(addr.to_string())
            }
            p => Spec::Checkpoint(PathBuf::from(p)),
        })
    }

    /// The policy that plays this side.
    pub fn policy(&self) -> crate::Result<Policy> {
        match self {
            Spec::BuiltIn(b) => Ok(Policy::BuiltIn(*b)),
            Spec::Checkpoint(path) => Ok(Policy::Agents(Box::new(load_agents(path)?))),
            Spec::Remote(addr) => Err(Error::Spec {
                spec: format!("remote:{addr}"),
                reason: "plays through its server, not in this process".into(),
            }),
        }
    }

    pub fn name(&self) -> String {
        match self {
            Spec::BuiltIn(b) => format!("{b:?}").to_lowercase(),
            Spec::Checkpoint(p) => p.display().to_string(),
            Spec::Remote(a) => format!("remote:{a}"),
        }
    }
}

/// The acting networks of a checkpoint, with the shapes its own config gives.
pub fn load_agents(path: &Path) -> crate::Result<AgentSet> {
    if trainer::is_policy(path) {
        return Ok(trainer::load_policy(path)?.0);
    }
    let loaded = trainer::load_checkpoint(path)?;
    let cfg = trainer::config_of(&loaded)?;
    // the template's weights are overwritten at once: any seed will do
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    let template = AgentSet::new(cfg.agent, &cfg.net, &mut rng);
    trainer::agents_from(&loaded.weights, &template).map_err(|e| {
        Error::Trainer(trainer::Error::Checkpoint {
            path: loaded.dir.clone(),
            reason: e.to_string(),
        })
    })
}

/// The paper's table for one pairing, home's point of view.
pub fn table_markdown(home: &str, away: &str, s: &Summary) -> String {
    format!(
        "| home | away | games | score | concede | score diff | score-concede rate | win rate | draw rate |\n|---|---|---|---|---|---|---|---|---|\n| {home} | {away} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:+.2} | {:.3} | {:.2} | {:.2} |\n",
        s.games, s.score_mean, s.score_std, s.concede_mean, s.concede_std, s.score_diff, s.score_concede_rate, s.win_rate, s.draw_rate
    )
}

/// The same as CSV (header and one row).
pub fn table_csv(home: &str, away: &str, s: &Summary) -> String {
    format!(
        "home,away,games,score_mean,score_std,concede_mean,concede_std,score_diff,score_concede_rate,win_rate,draw_rate\n{home},{away},{},{},{},{},{},{},{},{},{}\n",
        s.games, s.score_mean, s.score_std, s.concede_mean, s.concede_std, s.score_diff, s.score_concede_rate, s.win_rate, s.draw_rate
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse() {
        assert_eq!(
            Spec::parse("scripted").expect("ok"),
            Spec::BuiltIn(BuiltIn::Scripted)
        );
        assert_eq!(
            Spec::parse("runs/a").expect("ok"),
            Spec::Checkpoint("runs/a".into())
        );
        assert_eq!(
            Spec::parse("remote:127.0.0.1:1").expect("ok"),
            Spec::Remote("127.0.0.1:1".into())
        );
        assert!(Spec::parse("remote:").is_err());
    }

    #[test]
    fn table_has_the_paper_columns() {
        let s = Summary::of(&[[3, 1], [0, 0], [1, 2]]);
        let md = table_markdown("a", "b", &s);
        assert!(
            md.contains("| a | b | 3 | 1.33 ± 1.25 | 1.00 ± 0.82 | +0.33 | 0.571 | 0.33 | 0.33 |"),
            "{md}"
        );
        assert_eq!(table_csv("a", "b", &s).lines().count(), 2);
    }
}
