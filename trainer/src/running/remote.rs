//! `Remote`: the trainer's games as matches on one or more soccer.v1 servers. The worlds are
//! split over the servers; every decision is one Step per server, sent concurrently, over a
//! `Play` stream where the server has one (a unary Step otherwise). The home team is the
//! learner; the away team is the server's built-in team or driven by this client, which may
//! have the server play a built-in team's commands for it on a decision (self-play's warm-up
//! team).

use rand_chacha::ChaCha8Rng;
use soccer_proto::convert::{create_request, team_obs, Driver, Order};
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_client::SoccerClient;
use soccer_world::scripted::random_commands;
use soccer_world::{BuiltIn, Command, TeamAction, TeamId, TeamStep, WorldConfig, ROBOTS_PER_TEAM};
use tonic::transport::Channel;

use crate::error::IoContext;
pub use crate::running::backend::Seat;
use crate::running::backend::{Away, Backend, Outcome, TeamObs};

/// Who drives the away team of the remote matches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemoteAway {
    /// The server's built-in team.
    Server(BuiltIn),
    /// This client, through the away token (agent opponents).
    Client,
    /// Another client that joins with the away token (a remote opponent, any language).
    Joined,
}

/// How long a decision waits for a joined opponent, and it for the learner (which pauses to
/// learn between decisions).
const JOINED_DEADLINE_MS: u32 = 120_000;

/// Starts `template` with `sh -c` for a seat; {addr}, {match}, {team} and {token} are
/// replaced by the seat's.
pub fn spawn_join(template: &str, seat: &Seat) -> crate::Result<std::process::Child> {
    let cmd = template
        .replace("{addr}", &seat.addr)
        .replace("{match}", &seat.match_id)
        .replace("{team}", seat.team)
        .replace("{token}", &seat.token);
    std::process::Command::new("sh")
        .arg("-c")
        .arg(&cmd)
        .spawn()
        .io("starting the join command", &cmd)
}

/// Gives a joined client a few seconds to end by itself after its match, then stops it.
pub fn finish_join(mut c: std::process::Child) {
    let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while std::time::Instant::now() < until {
        if let Ok(Some(_)) = c.try_wait() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let _ = c.kill();
    let _ = c.wait();
}

/// A `Play` stream: each request sent is answered in order by one response.
struct PlayStream {
    tx: tokio::sync::mpsc::Sender<pb::StepRequest>,
    answers: tonic::Streaming<pb::StepResponse>,
}

impl PlayStream {
    /// Opens one; `None` when the server has no Play (an older server: unary Steps then).
    async fn open(client: &mut SoccerClient<Channel>) -> Result<Option<PlayStream>, tonic::Status> {
        let (tx, rx) = tokio::sync::mpsc::channel(1);
        match client
            .play(tokio_stream::wrappers::ReceiverStream::new(rx))
            .await
        {
            Ok(r) => Ok(Some(PlayStream {
                tx,
                answers: r.into_inner(),
            })),
            Err(s) if s.code() == tonic::Code::Unimplemented => Ok(None),
            Err(s) => Err(s),
        }
    }

    async fn step(&mut self, r: pb::StepRequest) -> Result<pb::StepResponse, tonic::Status> {
        self.tx
            .send(r)
            .await
            .map_err(|_| tonic::Status::unavailable("the Play stream is closed"))?;
        self.answers
            .message()
            .await?
            .ok_or_else(|| tonic::Status::unavailable("the server ended the Play stream"))
    }
}

struct Conn {
    addr: String,
    client: SoccerClient<Channel>,
    /// The decisions' stream; reopened after a refusal ended it.
    play: Option<PlayStream>,
    /// The server has Play (false: unary Steps).
    streams: bool,
    match_id: String,
    home: String,
    away: String,
    /// The match's owner credential (Reset, Snapshot, Restore, CloseMatch).
    owner: String,
    worlds: usize,
}

/// Matches on soccer.v1 servers.
pub struct Remote {
    rt: tokio::runtime::Runtime,
    conns: Vec<Conn>,
    away: RemoteAway,
    obs: Vec<[TeamObs; 2]>,
    over: Vec<bool>,
    frame: Vec<u32>,
}

impl std::fmt::Debug for Remote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Remote")
            .field("servers", &self.conns.len())
            .field("games", &self.obs.len())
            .finish()
    }
}

/// One team's commands in one world as soccer.v1 raw commands.
fn raw_actions(c: &[Command; ROBOTS_PER_TEAM]) -> pb::TeamActions {
    pb::TeamActions::from(&TeamAction::Raw(c.to_vec()))
}

impl Conn {
    /// One decision over the Play stream (opened again if a refusal ended the last one), or a
    /// unary Step where the server has no Play.
    async fn step(&mut self, r: pb::StepRequest) -> Result<pb::StepResponse, tonic::Status> {
        if !self.streams {
            return Ok(self.client.step(r).await?.into_inner());
        }
        if self.play.is_none() {
            self.play = PlayStream::open(&mut self.client).await?;
        }
        let Some(p) = self.play.as_mut() else {
            return Ok(self.client.step(r).await?.into_inner());
        };
        let out = p.step(r).await;
        if out.is_err() {
            self.play = None;
        }
        out
    }
}

impl Remote {
    /// Whether every server's decisions go over a Play stream.
    pub fn streamed(&self) -> bool {
        self.conns.iter().all(|c| c.streams)
    }

    /// `n` games split over `servers` (`host:port`), world `i` of the run seeded as in process.
    pub fn connect(
        servers: &[String],
        cfg: &WorldConfig,
        n: usize,
        seed: u64,
        away: RemoteAway,
    ) -> crate::Result<Remote> {
        if servers.is_empty() {
            return Err(crate::Error::Unsupported(
                "--server needs at least one address".into(),
            ));
        }
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .io("starting", "the gRPC client's runtime")?;
        let per = n.div_ceil(servers.len());
        let mut conns = Vec::new();
        let mut offset = 0;
        for addr in servers {
            let worlds = per.min(n - offset);
            if worlds == 0 {
                break;
            }
            let (url, mut client) = rt.block_on(connect_client(addr))?;
            // the server seeds world i with derive_seed(seed, i): offset the seed per server
            let seed = if servers.len() == 1 {
                seed
            } else {
                soccer_world::derive_seed(seed, 10_000 + offset as u64)
            };
            let away_driver = match away {
                RemoteAway::Server(b) => Driver::BuiltIn(b),
                RemoteAway::Client | RemoteAway::Joined => Driver::Client,
            };
            let mut req = create_request(cfg, seed, worlds, [Driver::Client, away_driver]);
            if away == RemoteAway::Joined {
                req.deadline_ms = JOINED_DEADLINE_MS;
            }
            let m = rt
                .block_on(client.create_match(req))
                .map_err(|status| crate::Error::Refused {
                    call: format!("CreateMatch on {url}"),
                    status,
                })?
                .into_inner();
            let play = rt
                .block_on(PlayStream::open(&mut client))
                .map_err(|status| crate::Error::Refused {
                    call: format!("Play on {url}"),
                    status,
                })?;
            conns.push(Conn {
                addr: addr.clone(),
                client,
                streams: play.is_some(),
                play,
                match_id: m.match_id,
                home: m.home_token,
                away: m.away_token,
                owner: m.owner_token,
                worlds,
            });
            offset += worlds;
        }
        let mut remote = Remote {
            rt,
            conns,
            away,
            obs: Vec::new(),
            over: Vec::new(),
            frame: Vec::new(),
        };
        remote.reset_all()?;
        Ok(remote)
    }

    fn reset_all(&mut self) -> crate::Result<()> {
        self.obs.clear();
        self.over.clear();
        self.frame.clear();
        for k in 0..self.conns.len() {
            let views = self.reset_conn(k, Vec::new())?;
            for v in views {
                self.obs.push(v);
                self.over.push(false);
                self.frame.push(0);
            }
        }
        Ok(())
    }

    /// The away team's current view of match `k`, when this client drives it.
    fn away_view(&mut self, k: usize) -> crate::Result<Option<pb::StepResponse>> {
        let c = &mut self.conns[k];
        if self.away != RemoteAway::Client {
            return Ok(None);
        }
        let req = pb::ObserveRequest {
            match_id: c.match_id.clone(),
            token: c.away.clone(),
        };
        Ok(Some(self.rt.block_on(c.client.observe(req))?.into_inner()))
    }

    fn reset_conn(&mut self, k: usize, worlds: Vec<u32>) -> crate::Result<Vec<[TeamObs; 2]>> {
        let c = &mut self.conns[k];
        let home = self
            .rt
            .block_on(c.client.reset(pb::ResetRequest {
                match_id: c.match_id.clone(),
                token: c.owner.clone(),
                worlds: worlds.clone(),
            }))?
            .into_inner();
        let away = self.away_view(k)?;
        home.worlds
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let a = match &away {
                    Some(a) => team_obs(&a.worlds[i])?,
                    None => team_obs(h)?,
                };
                Ok([team_obs(h)?, a])
            })
            .collect()
    }

    /// The server and world index of game `i`.
    fn locate(&self, mut i: usize) -> (usize, usize) {
        for (k, c) in self.conns.iter().enumerate() {
            if i < c.worlds {
                return (k, i);
            }
            i -= c.worlds;
        }
        (self.conns.len() - 1, i)
    }

    /// Snapshot bytes of every match, in order.
    fn snapshots(&mut self) -> crate::Result<Vec<Vec<u8>>> {
        let mut out = Vec::new();
        for c in &mut self.conns {
            out.push(
                self.rt
                    .block_on(c.client.snapshot(pb::SnapshotRequest {
                        match_id: c.match_id.clone(),
                        token: c.owner.clone(),
                    }))?
                    .into_inner()
                    .data,
            );
        }
        Ok(out)
    }

    /// Puts the matches back to `snapshot`'s bytes (resume onto fresh matches).
    pub fn restore(&mut self, bytes: &[u8]) -> crate::Result<()> {
        let snaps: Vec<Vec<u8>> =
            bincode::deserialize(bytes).map_err(|e| crate::Error::corrupt("remote matches", e))?;
        if snaps.len() != self.conns.len() {
            return Err(crate::Error::Unsupported(format!(
                "the checkpoint holds {} matches, --server names {} servers",
                snaps.len(),
                self.conns.len()
            )));
        }
        for (c, data) in self.conns.iter_mut().zip(snaps) {
            self.rt.block_on(c.client.restore(pb::RestoreRequest {
                match_id: c.match_id.clone(),
                token: c.owner.clone(),
                data,
            }))?;
        }
        let mut obs = Vec::new();
        for k in 0..self.conns.len() {
            let c = &mut self.conns[k];
            let h = self
                .rt
                .block_on(c.client.observe(pb::ObserveRequest {
                    match_id: c.match_id.clone(),
                    token: c.home.clone(),
                }))?
                .into_inner();
            let a = self.away_view(k)?;
            for (i, w) in h.worlds.iter().enumerate() {
                let away = match &a {
                    Some(a) => team_obs(&a.worlds[i])?,
                    None => team_obs(w)?,
                };
                obs.push(([team_obs(w)?, away], w.game_over, w.frame));
            }
        }
        self.over = obs.iter().map(|o| o.1).collect();
        self.frame = obs.iter().map(|o| o.2).collect();
        self.obs = obs.into_iter().map(|o| o.0).collect();
        Ok(())
    }
}

impl Backend for Remote {
    fn len(&self) -> usize {
        self.obs.len()
    }

    fn observe(&self, i: usize, team: TeamId) -> TeamObs {
        self.obs[i][team.index()]
    }

    fn game_over(&self, i: usize) -> bool {
        self.over[i]
    }

    fn step(
        &mut self,
        home: &[[Command; ROBOTS_PER_TEAM]],
        away: Away<'_>,
        rng: &mut ChaCha8Rng,
    ) -> crate::Result<Vec<Outcome>> {
        match (away, self.away) {
            (Away::BuiltIn(b), RemoteAway::Server(s)) if b == s => {}
            (Away::Commands(_) | Away::BuiltIn(_), RemoteAway::Client) => {}
            (Away::Joined, RemoteAway::Joined) => {}
            (a, r) => {
                return Err(crate::Error::Unsupported(format!(
                    "the remote matches' away team is {r:?}, the trainer asked for {a:?}"
                )))
            }
        }
        // what this client sends for the away team of every game, when it drives that team
        let n = self.obs.len();
        let away_orders: Option<Vec<pb::TeamActions>> = match (away, self.away) {
            (Away::Commands(a), _) => Some(a.iter().map(raw_actions).collect()),
            // the random team needs no world: drawn here, from the run's generator, as the
            // in-process games draw it (the server would draw from its match's own)
            (Away::BuiltIn(BuiltIn::Random), RemoteAway::Client) => {
                Some((0..n).map(|_| raw_actions(&random_commands(rng))).collect())
            }
            // the server computes the built-in team's commands from its worlds
            (Away::BuiltIn(b), RemoteAway::Client) => {
                Some(vec![pb::TeamActions::from(&Order::BuiltIn(b)); n])
            }
            _ => None,
        };
        let mut reqs = Vec::new();
        let mut offset = 0;
        for c in &self.conns {
            let worlds = (offset..offset + c.worlds)
                .map(|i| raw_actions(&home[i]))
                .collect();
            let (other_token, other_worlds) = match &away_orders {
                Some(a) => (c.away.clone(), a[offset..offset + c.worlds].to_vec()),
                None => (String::new(), Vec::new()),
            };
            reqs.push(pb::StepRequest {
                match_id: c.match_id.clone(),
                token: c.home.clone(),
                worlds,
                other_token,
                other_worlds,
            });
            offset += c.worlds;
        }
        let futures = self
            .conns
            .iter_mut()
            .zip(reqs)
            .map(|(c, r)| async move { c.step(r).await });
        let responses = self
            .rt
            .block_on(async { futures_join(futures.collect()).await });
        let mut out = Vec::with_capacity(self.obs.len());
        let mut i = 0;
        for r in responses {
            let r = r?;
            for (k, w) in r.worlds.iter().enumerate() {
                let home = TeamStep::try_from(w)?;
                let away_obs = match r.other_worlds.get(k) {
                    Some(a) => team_obs(a)?,
                    None => (home.obs, home.state, home.active),
                };
                self.obs[i] = [(home.obs, home.state, home.active), away_obs];
                self.over[i] = w.game_over;
                let frames = w.frame.saturating_sub(self.frame[i]);
                self.frame[i] = w.frame;
                out.push(Outcome {
                    home,
                    frames,
                    terminated: w.terminated,
                    truncated: w.truncated,
                });
                i += 1;
            }
        }
        Ok(out)
    }

    fn reset(&mut self, i: usize) -> crate::Result<()> {
        let (k, w) = self.locate(i);
        let views = self.reset_conn(k, vec![w as u32])?;
        let base = i - w;
        for (j, v) in views.into_iter().enumerate() {
            if j == w {
                self.obs[base + j] = v;
                self.over[base + j] = false;
                self.frame[base + j] = 0;
            }
        }
        Ok(())
    }

    fn snapshot(&mut self) -> crate::Result<Vec<u8>> {
        Ok(bincode::serialize(&self.snapshots()?)?)
    }

    fn seats(&self) -> Vec<Seat> {
        if self.away != RemoteAway::Joined {
            return Vec::new();
        }
        self.conns
            .iter()
            .map(|c| Seat {
                addr: c.addr.clone(),
                match_id: c.match_id.clone(),
                team: "away",
                token: c.away.clone(),
            })
            .collect()
    }
}

impl Drop for Remote {
    /// Closes the matches, so that the servers free them and joined clients see the end.
    fn drop(&mut self) {
        for c in &mut self.conns {
            let req = pb::CloseMatchRequest {
                match_id: c.match_id.clone(),
                token: c.owner.clone(),
            };
            let _ = self.rt.block_on(async {
                tokio::time::timeout(std::time::Duration::from_secs(5), c.client.close_match(req))
                    .await
            });
        }
    }
}

/// Awaits every future, in order.
async fn futures_join<F: std::future::Future>(fs: Vec<F>) -> Vec<F::Output> {
    let handles: Vec<_> = fs.into_iter().collect();
    let mut out = Vec::with_capacity(handles.len());
    // sequential awaits would serialise the servers: poll them together
    let mut pinned: Vec<std::pin::Pin<Box<F>>> = handles.into_iter().map(Box::pin).collect();
    let mut done: Vec<Option<F::Output>> = (0..pinned.len()).map(|_| None).collect();
    std::future::poll_fn(|cx| {
        let mut pending = false;
        for (k, f) in pinned.iter_mut().enumerate() {
            if done[k].is_none() {
                match f.as_mut().poll(cx) {
                    std::task::Poll::Ready(v) => done[k] = Some(v),
                    std::task::Poll::Pending => pending = true,
                }
            }
        }
        if pending {
            std::task::Poll::Pending
        } else {
            std::task::Poll::Ready(())
        }
    })
    .await;
    out.extend(done.into_iter().flatten());
    out
}

/// A client of the soccer server at `addr` (`host:port` or a URL), with large message limits.
pub async fn connect_client(addr: &str) -> crate::Result<(String, SoccerClient<Channel>)> {
    let url = if addr.starts_with("http") {
        addr.to_string()
    } else {
        format!("http://{addr}")
    };
    // a request's headers and body in one write (soccer_proto::channel)
    let channel = soccer_proto::channel::connect(url.clone())
        .await
        .map_err(|source| crate::Error::Connect {
            url: url.clone(),
            source,
        })?;
    let client = SoccerClient::new(channel)
        .max_decoding_message_size(256 << 20)
        .max_encoding_message_size(256 << 20);
    Ok((url, client))
}
