//! The tonic service: every RPC of soccer.v1 over the match registry.

use std::sync::Arc;
use std::time::Duration;

use soccer_proto::convert::{world_step, Order};
use soccer_proto::v1 as pb;
use soccer_proto::v1::soccer_server::Soccer;
use tonic::{Request, Response, Status};

use soccer_world::{EnvStep, TeamId};

use super::error::ServerError;
use super::lockstep::{decide, on_match};
use super::matches::{drivers, world_config, Match, MatchOptions, Registry, MAX_RECORDED_FRAMES};
use super::spec::spec;

/// Frames in one message of a Recording stream.
const RECORDING_CHUNK: usize = 1000;

/// The soccer.v1 service.
#[derive(Clone)]
pub struct SoccerService {
    pub registry: Arc<Registry>,
}

fn view(m: &Match, team: TeamId, steps: Option<&[Option<EnvStep>]>) -> Vec<pb::WorldStep> {
    m.envs
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let frame = e.world().referee().frame;
            match steps.and_then(|s| s.get(i)).and_then(Option::as_ref) {
                Some(s) => world_step(
                    &s.teams[team.index()],
                    Some(s),
                    frame,
                    e.game_over(),
                    m.global_state,
                ),
                None => world_step(
                    &e.observe()[team.index()],
                    None,
                    frame,
                    e.game_over(),
                    m.global_state,
                ),
            }
        })
        .collect()
}

/// What `team` sees of every world now, outside a Step (Reset, Observe).
fn observed(m: &Match, team: TeamId) -> pb::StepResponse {
    pb::StepResponse {
        worlds: view(m, team, None),
        late_decisions: m.late[team.index()],
        other_worlds: Vec::new(),
        slow_ms: m.slow_ms[team.index()],
    }
}

fn orders(worlds: &[pb::TeamActions]) -> Result<Vec<Order>, ServerError> {
    worlds
        .iter()
        .enumerate()
        .map(|(i, w)| {
            Order::try_from(w).map_err(|e| ServerError::InvalidArgument(format!("world {i}: {e}")))
        })
        .collect()
}

#[tonic::async_trait]
impl Soccer for SoccerService {
    async fn get_spec(&self, _: Request<pb::GetSpecRequest>) -> Result<Response<pb::Spec>, Status> {
        Ok(Response::new(spec(self.registry.limits.max_worlds as u32)))
    }

    async fn create_match(
        &self,
        req: Request<pb::CreateMatchRequest>,
    ) -> Result<Response<pb::CreateMatchResponse>, Status> {
        let r = req.into_inner();
        let cfg = world_config(&r)?;
        let drivers = drivers(&r)?;
        let worlds = r.worlds.max(1) as usize;
        let ms = |v: u32| (v > 0).then(|| Duration::from_millis(v as u64));
        let opts = MatchOptions {
            seed: r.seed,
            drivers,
            global_state: r.global_state,
            deadline: ms(r.deadline_ms),
            join_timeout: ms(r.join_timeout_ms),
            open: false,
            record: r.record,
        };
        let game = 2 * cfg.timing.half_frames;
        if r.record && game > MAX_RECORDED_FRAMES {
            return Err(ServerError::InvalidArgument(format!(
                "CreateMatch: record with games of {game} frames; a recorded game may have at \
                 most {MAX_RECORDED_FRAMES}"
            ))
            .into());
        }
        let registry = self.registry.clone();
        let made = tokio::task::spawn_blocking(move || registry.create(cfg, worlds, opts))
            .await
            .map_err(|e| ServerError::Internal(format!("CreateMatch: {e}")))??;
        tracing::info!(match_id = %made.id, worlds, ?drivers, "match created");
        let [home, away] = made.tokens;
        Ok(Response::new(pb::CreateMatchResponse {
            match_id: made.id,
            home_token: home.unwrap_or_default(),
            away_token: away.unwrap_or_default(),
            owner_token: made.owner,
        }))
    }

    async fn reset(
        &self,
        req: Request<pb::ResetRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        let r = req.into_inner();
        let arc = self.registry.get(&r.match_id)?;
        let resp = on_match(&arc, move |m| {
            m.check_owner(&r.token, "Reset")?;
            m.reset(&r.worlds)?;
            Ok(observed(m, TeamId::Home))
        })
        .await?;
        Ok(Response::new(resp))
    }

    async fn step(
        &self,
        req: Request<pb::StepRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        Ok(Response::new(self.step_one(req.into_inner()).await?))
    }

    type PlayStream = std::pin::Pin<
        Box<dyn tokio_stream::Stream<Item = Result<pb::StepResponse, Status>> + Send + 'static>,
    >;

    async fn play(
        &self,
        req: Request<tonic::Streaming<pb::StepRequest>>,
    ) -> Result<Response<Self::PlayStream>, Status> {
        let mut inbound = req.into_inner();
        let service = self.clone();
        // one request at a time, in order; the next is read while this one's answer travels
        let (tx, rx) = tokio::sync::mpsc::channel(2);
        let stopping = self.registry.stopping();
        tokio::spawn(async move {
            tokio::pin!(stopping);
            loop {
                let next = tokio::select! {
                    m = inbound.message() => m,
                    _ = &mut stopping => break,
                };
                let out = match next {
                    Ok(Some(r)) => service.step_one(r).await,
                    Ok(None) => break,
                    Err(status) => Err(status),
                };
                let refused = out.is_err();
                if tx.send(out).await.is_err() || refused {
                    break;
                }
            }
        });
        Ok(Response::new(Box::pin(
            tokio_stream::wrappers::ReceiverStream::new(rx),
        )))
    }

    async fn observe(
        &self,
        req: Request<pb::ObserveRequest>,
    ) -> Result<Response<pb::StepResponse>, Status> {
        let r = req.into_inner();
        let arc = self.registry.get(&r.match_id)?;
        let resp = on_match(&arc, move |m| {
            let team = m.viewer_of(&r.token)?;
            Ok(observed(m, team))
        })
        .await?;
        Ok(Response::new(resp))
    }

    async fn snapshot(
        &self,
        req: Request<pb::SnapshotRequest>,
    ) -> Result<Response<pb::SnapshotResponse>, Status> {
        let r = req.into_inner();
        let arc = self.registry.get(&r.match_id)?;
        let key = self.registry.key.clone();
        let data = on_match(&arc, move |m| {
            m.check_owner(&r.token, "Snapshot")?;
            m.snapshot(&key)
        })
        .await?;
        Ok(Response::new(pb::SnapshotResponse { data }))
    }

    async fn restore(
        &self,
        req: Request<pb::RestoreRequest>,
    ) -> Result<Response<pb::RestoreResponse>, Status> {
        let r = req.into_inner();
        let arc = self.registry.get(&r.match_id)?;
        let key = self.registry.key.clone();
        on_match(&arc, move |m| {
            m.check_owner(&r.token, "Restore")?;
            m.restore(&r.data, &key)
        })
        .await?;
        Ok(Response::new(pb::RestoreResponse {}))
    }

    type RecordingStream = std::pin::Pin<
        Box<dyn tokio_stream::Stream<Item = Result<pb::RecordingChunk, Status>> + Send + 'static>,
    >;

    async fn recording(
        &self,
        req: Request<pb::RecordingRequest>,
    ) -> Result<Response<Self::RecordingStream>, Status> {
        let r = req.into_inner();
        let arc = self.registry.get(&r.match_id)?;
        let frames = on_match(&arc, move |m| {
            m.viewer_of(&r.token)?;
            m.recording(r.world)
        })
        .await?;
        let chunks: Vec<Result<pb::RecordingChunk, Status>> = frames
            .chunks(RECORDING_CHUNK)
            .map(|c| {
                Ok(pb::RecordingChunk {
                    frames: c.iter().map(pb::RecordedFrame::from).collect(),
                })
            })
            .collect();
        Ok(Response::new(Box::pin(tokio_stream::iter(chunks))))
    }

    async fn close_match(
        &self,
        req: Request<pb::CloseMatchRequest>,
    ) -> Result<Response<pb::CloseMatchResponse>, Status> {
        let r = req.into_inner();
        let arc = self.registry.get(&r.match_id)?;
        {
            // a failed match can still be closed
            let mut m = arc.lock().await;
            m.check_owner(&r.token, "CloseMatch")?;
            m.close();
        }
        self.registry.remove(&r.match_id);
        tracing::info!(match_id = %r.match_id, "match closed");
        Ok(Response::new(pb::CloseMatchResponse {}))
    }
}

impl SoccerService {
    /// One Step: what the unary call and each message of a Play stream do.
    async fn step_one(&self, r: pb::StepRequest) -> Result<pb::StepResponse, Status> {
        let r = Arc::new(r);
        let arc = self.registry.get(&r.match_id)?;
        let req = r.clone();
        let submit = move |m: &mut Match| {
            let r = req;
            let team = m.team_of(&r.token)?;
            let mine = m.validate(team, &orders(&r.worlds)?)?;
            // both teams in one call (self-play by one client)
            let other = if r.other_token.is_empty() {
                None
            } else {
                let t = m.team_of(&r.other_token)?;
                if t == team {
                    return Err(ServerError::InvalidArgument(
                        "other_token drives the same team as token".into(),
                    ));
                }
                Some((t, m.validate(t, &orders(&r.other_worlds)?)?))
            };
            let mut advanced = false;
            if let Some((t, cmds)) = other {
                advanced |= m.submit(t, cmds);
            }
            advanced |= m.submit(team, mine);
            Ok(Ok((team, advanced)))
        };
        Ok(decide(&arc, submit, move |m, team| answer(m, team, &r)).await?)
    }
}

/// The answer to `r` from `team`'s view of the decision just played.
fn answer(m: &Match, team: TeamId, r: &pb::StepRequest) -> Result<pb::StepResponse, ServerError> {
    let last = m
        .last()
        .ok_or_else(|| ServerError::Internal("no decision result".into()))?;
    let other_worlds = if r.other_token.is_empty() {
        Vec::new()
    } else {
        view(m, team.other(), Some(&last))
    };
    Ok(pb::StepResponse {
        worlds: view(m, team, Some(&last)),
        late_decisions: m.late[team.index()],
        other_worlds,
        slow_ms: m.slow_ms[team.index()],
    })
}
