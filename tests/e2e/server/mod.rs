//! The soccer.v1 server over real sockets, by topic: trajectories equal to the in-process
//! world (`games`), lockstep and deadlines (`lockstep`), snapshots (`snapshots`), every error
//! status, limits and reaping, tokens (`refusals`), health and reflection (`health`); the
//! helpers they share here.

mod games;
mod health;
mod lockstep;
mod refusals;
mod snapshots;

use soccer_proto::v1 as pb;

use crate::support::*;

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Health checking answers SERVING for soccer.v1.Soccer.
async fn assert_serving(
    health: &mut tonic_health::pb::health_client::HealthClient<tonic::transport::Channel>,
) {
    let status = health
        .check(tonic_health::pb::HealthCheckRequest {
            service: "soccer.v1.Soccer".into(),
        })
        .await
        .expect("health answers")
        .into_inner();
    assert_eq!(
        status.status,
        tonic_health::pb::health_check_response::ServingStatus::Serving as i32
    );
}

/// The match `req` creates on `c`, as the server answers it (its id and both tokens).
async fn new_match(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    req: pb::CreateMatchRequest,
) -> pb::CreateMatchResponse {
    c.create_match(req).await.expect("create").into_inner()
}

/// The match `req` creates on `c`, reset by its owner: ready for the first decision.
async fn started_match(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    req: pb::CreateMatchRequest,
) -> pb::CreateMatchResponse {
    let m = new_match(c, req).await;
    reset_all(c, &m.match_id, &m.owner_token).await;
    m
}

/// A match of `seed` with one client team against the scripted team, reset; its id, the home
/// team's token and the owner's.
async fn client_vs_scripted(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    seed: u64,
) -> (String, String, String) {
    let m = started_match(c, create(seed, 1, pb::Driver::Client, pb::Driver::Scripted)).await;
    (m.match_id, m.home_token, m.owner_token)
}

/// One team's decision in match `mid` (token `t`): its orders for each world, in order.
fn step_worlds(mid: &str, t: &str, worlds: Vec<pb::TeamActions>) -> pb::StepRequest {
    pb::StepRequest {
        match_id: mid.into(),
        token: t.into(),
        worlds,
        ..Default::default()
    }
}

/// One client's decision for both teams of match `mid`: `worlds` with token `t`, and
/// `other_worlds` with `other_t` for the other team.
fn step_both(
    mid: &str,
    t: &str,
    worlds: Vec<pb::TeamActions>,
    other_t: &str,
    other_worlds: Vec<pb::TeamActions>,
) -> pb::StepRequest {
    pb::StepRequest {
        other_token: other_t.into(),
        other_worlds,
        ..step_worlds(mid, t, worlds)
    }
}

/// One team's decision in a match of one world: the action ids of its five robots.
fn step_req(mid: &str, t: &str, ids: [u32; 5]) -> pb::StepRequest {
    step_worlds(mid, t, discrete(1, ids))
}

/// The status with which `c` refuses the step `req`.
async fn step_refused(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    req: pb::StepRequest,
) -> tonic::Status {
    c.step(req).await.expect_err("refused")
}

/// Restore `data` into match `mid` with the owner token `t`.
fn restore_req(mid: &str, t: &str, data: Vec<u8>) -> pb::RestoreRequest {
    pb::RestoreRequest {
        match_id: mid.into(),
        token: t.into(),
        data,
    }
}

async fn snapshot_of(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    mid: &str,
    t: &str,
) -> Vec<u8> {
    c.snapshot(pb::SnapshotRequest {
        match_id: mid.into(),
        token: t.into(),
    })
    .await
    .expect("snapshot")
    .into_inner()
    .data
}
