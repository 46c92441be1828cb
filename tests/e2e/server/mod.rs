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

/// A match of `seed` with one client team against the scripted team, reset; its id and token.
async fn client_vs_scripted(
    c: &mut soccer_proto::v1::soccer_client::SoccerClient<tonic::transport::Channel>,
    seed: u64,
) -> (String, String) {
    let m = c
        .create_match(create(seed, 1, pb::Driver::Client, pb::Driver::Scripted))
        .await
        .expect("create")
        .into_inner();
    reset_all(c, &m.match_id, &m.home_token).await;
    (m.match_id, m.home_token)
}

fn step_req(mid: &str, t: &str, ids: [u32; 5]) -> pb::StepRequest {
    pb::StepRequest {
        match_id: mid.into(),
        token: t.into(),
        worlds: discrete(1, ids),
        ..Default::default()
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
