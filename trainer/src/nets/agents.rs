//! The learner team's agents: one network per role (GK; D1/D2 share one; F1/F2 share one),
//! input = observation + one-hot last action; greedy and ε-greedy acting with hidden state.

use rand::Rng;

use soccer_world::{Role, N_ACTIONS, N_ROLES, OBS_DIM, ROBOTS_PER_TEAM};

use crate::nets::qnet::{AgentKind, NetShape, QNet, Tape};
use crate::nets::NetConfig;

/// Input length of an agent network.
pub const INPUT_DIM: usize = OBS_DIM + N_ACTIONS;

/// Role (0 GK, 1 D, 2 F) and index within the role of each slot.
pub const SLOT_ROLE: [(usize, usize); ROBOTS_PER_TEAM] = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 1)];
/// Every slot of a team, in order (GK, D1, D2, F1, F2).
pub const ALL_SLOTS: [usize; ROBOTS_PER_TEAM] = [0, 1, 2, 3, 4];
/// Agents per role.
pub const ROLE_SIZE: [usize; N_ROLES] = [1, 2, 2];

/// Parameters of the three role networks.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentSet {
    pub net: QNet,
    pub params: [Vec<f32>; N_ROLES],
}

impl AgentSet {
    pub fn shape(kind: AgentKind, cfg: &NetConfig) -> NetShape {
        NetShape {
            kind,
            input: INPUT_DIM,
            hidden: cfg.hidden,
            rnn: cfg.rnn,
            head: cfg.head,
            actions: N_ACTIONS,
        }
    }

    /// Fresh networks from the caller's RNG.
    pub fn new(kind: AgentKind, cfg: &NetConfig, rng: &mut impl Rng) -> AgentSet {
        let net = QNet::new(Self::shape(kind, cfg));
        let params = [net.init(rng), net.init(rng), net.init(rng)];
        AgentSet { net, params }
    }

    /// Role name of role index `r`.
    pub fn role_name(r: usize) -> &'static str {
        Role::ALL[r].short()
    }
}

/// Writes an agent's input row: its observation, then the one-hot of its last action.
pub fn write_input(out: &mut [f32], obs: &[f32], last_action: Option<u8>) {
    out[..OBS_DIM].copy_from_slice(obs);
    out[OBS_DIM..INPUT_DIM].fill(0.0);
    if let Some(a) = last_action {
        out[OBS_DIM + a as usize] = 1.0;
    }
}

/// Acting state of a team over `n` games: hidden states and last actions.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Actor {
    pub n: usize,
    /// Per role: (n · role size) × rnn.
    hidden: [Vec<f32>; N_ROLES],
    last: Vec<Option<u8>>,
    #[serde(skip)]
    inputs: [Vec<f32>; N_ROLES],
    #[serde(skip)]
    q: [Vec<f32>; N_ROLES],
    #[serde(skip)]
    tapes: [Tape; N_ROLES],
}

impl Actor {
    pub fn new(n: usize, rnn: usize) -> Actor {
        Actor {
            n,
            hidden: std::array::from_fn(|r| vec![0.0; n * ROLE_SIZE[r] * rnn]),
            last: vec![None; n * ROBOTS_PER_TEAM],
            inputs: Default::default(),
            q: Default::default(),
            tapes: Default::default(),
        }
    }

    /// Forgets every game's state.
    pub fn reset_all(&mut self, rnn: usize) {
        for i in 0..self.n {
            self.reset(i, rnn);
        }
    }

    /// Forgets game `i`'s hidden state and last actions (a new window starts).
    pub fn reset(&mut self, i: usize, rnn: usize) {
        for r in 0..N_ROLES {
            let k = ROLE_SIZE[r] * rnn;
            self.hidden[r][i * k..(i + 1) * k].fill(0.0);
        }
        for s in 0..ROBOTS_PER_TEAM {
            self.last[i * ROBOTS_PER_TEAM + s] = None;
        }
    }

    /// One decision for every game: `obs[i][slot]`; returns the Q values `q[i][slot][action]`
    /// after advancing the hidden states.
    pub fn q_values(
        &mut self,
        agents: &AgentSet,
        obs: &[&[[f32; OBS_DIM]; ROBOTS_PER_TEAM]],
    ) -> Vec<[[f32; N_ACTIONS]; ROBOTS_PER_TEAM]> {
        let n = self.n;
        for r in 0..N_ROLES {
            self.inputs[r].resize(n * ROLE_SIZE[r] * INPUT_DIM, 0.0);
            self.q[r].resize(n * ROLE_SIZE[r] * N_ACTIONS, 0.0);
        }
        for (i, o) in obs.iter().enumerate() {
            for (slot, &(r, j)) in SLOT_ROLE.iter().enumerate() {
                let row = i * ROLE_SIZE[r] + j;
                write_input(
                    &mut self.inputs[r][row * INPUT_DIM..(row + 1) * INPUT_DIM],
                    &o[slot],
                    self.last[i * ROBOTS_PER_TEAM + slot],
                );
            }
        }
        for r in 0..N_ROLES {
            let rows = n * ROLE_SIZE[r];
            agents.net.forward(
                &agents.params[r],
                &self.inputs[r],
                1,
                rows,
                Some(&self.hidden[r]),
                &mut self.tapes[r],
                &mut self.q[r],
            );
            let h = agents.net.last_hidden(&self.tapes[r]);
            self.hidden[r].copy_from_slice(h);
        }
        (0..n)
            .map(|i| {
                std::array::from_fn(|slot| {
                    let (r, j) = SLOT_ROLE[slot];
                    let row = i * ROLE_SIZE[r] + j;
                    let mut q = [0.0; N_ACTIONS];
                    q.copy_from_slice(&self.q[r][row * N_ACTIONS..(row + 1) * N_ACTIONS]);
                    q
                })
            })
            .collect()
    }

    /// Records the actions taken in game `i`.
    pub fn record(&mut self, i: usize, actions: &[u8; ROBOTS_PER_TEAM]) {
        for (s, a) in actions.iter().enumerate() {
            self.last[i * ROBOTS_PER_TEAM + s] = Some(*a);
        }
    }
}

/// Index of the largest value (first on ties).
pub fn argmax(q: &[f32]) -> usize {
    let mut best = 0;
    for (i, v) in q.iter().enumerate() {
        if *v > q[best] {
            best = i;
        }
    }
    best
}

/// ε-greedy choice over `q`.
pub fn epsilon_greedy(q: &[f32], eps: f32, rng: &mut impl Rng) -> u8 {
    if rng.random::<f32>() < eps {
        rng.random_range(0..q.len()) as u8
    } else {
        argmax(q) as u8
    }
}
