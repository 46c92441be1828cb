//! Snapshots over the wire: restore continues bit-identically; altered or foreign snapshots are
//! refused before decoding; servers given one snapshot key accept each other's.

use env_server::server::ServerConfig;
use rand::SeedableRng;
use soccer_proto::v1 as pb;
use tonic::Code;

use crate::support::*;

use super::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn snapshot_and_restore_over_the_wire_continue_bit_identically() {
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let m = started_match(
        &mut c,
        create(7, 2, pb::Driver::Client, pb::Driver::Scripted),
    )
    .await;
    let (mid, t, o) = (m.match_id, m.home_token, m.owner_token);
    let step = |ids: [u32; 5]| step_worlds(&mid, &t, discrete(2, ids));
    for k in 0..10 {
        c.step(step([k % 20, 1, 2, 3, 4])).await.expect("step");
    }
    let snap = snapshot_of(&mut c, &mid, &o).await;
    let mut first = Vec::new();
    for k in 0..10 {
        first.push(
            c.step(step([0, k % 20, 17, 3, 16]))
                .await
                .expect("step")
                .into_inner(),
        );
    }
    c.restore(restore_req(&mid, &o, snap))
        .await
        .expect("restore");
    for k in 0..10 {
        let again = c
            .step(step([0, k % 20, 17, 3, 16]))
            .await
            .expect("step")
            .into_inner();
        assert_eq!(again, first[k as usize], "decision {k} after restore");
    }
    let err = c
        .restore(restore_req(&mid, &o, b"junk".to_vec()))
        .await
        .expect_err("refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn altered_or_foreign_snapshots_are_refused_before_decoding() {
    use tonic_health::pb::health_client::HealthClient;
    let server = TestServer::default().await;
    let mut c = server.client().await;
    let mut health = HealthClient::new(
        tonic::transport::Channel::from_shared(format!("http://{}", server.addr))
            .expect("uri")
            .connect()
            .await
            .expect("connect"),
    );
    let (mid, t, o) = client_vs_scripted(&mut c, 7).await;
    for k in 0..30 {
        c.step(step_req(&mid, &t, [k % 20, 1, 2, 17, 4]))
            .await
            .expect("step");
    }
    let snap = snapshot_of(&mut c, &mid, &o).await;
    // the same match's own snapshot restores
    c.restore(restore_req(&mid, &o, snap.clone()))
        .await
        .expect("its own snapshot");
    // a snapshot of another match of another seed, made by this server
    let (mid2, _, o2) = client_vs_scripted(&mut c, 8).await;
    let other = snapshot_of(&mut c, &mid2, &o2).await;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for i in 0..1000 {
        let b = soccer_world::testing::damaged_snapshot(&snap, &other, &mut rng);
        let err = c
            .restore(restore_req(&mid, &o, b))
            .await
            .expect_err("refused");
        assert_eq!(err.code(), Code::InvalidArgument, "mutation {i}: {err:?}");
        assert!(
            err.message().contains("MAC") || err.message().contains("not a soccer.v1"),
            "{}",
            err.message()
        );
        // the match plays on from where it was
        c.step(step_req(&mid, &t, [0, 1, 2, 3, 4]))
            .await
            .expect("the match still steps");
        if i % 100 == 0 {
            assert_serving(&mut health).await;
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn servers_given_one_snapshot_key_accept_each_others_snapshots() {
    let key = env_server::server::SnapshotKey::random();
    let keyed = || ServerConfig {
        snapshot_key: Some(key.clone()),
        ..ServerConfig::default()
    };
    let (a, b, other) = (
        TestServer::start(keyed()).await,
        TestServer::start(keyed()).await,
        TestServer::default().await,
    );
    let (mut ca, mut cb, mut co) = (a.client().await, b.client().await, other.client().await);
    let (mid, t, o) = client_vs_scripted(&mut ca, 3).await;
    for k in 0..10 {
        ca.step(step_req(&mid, &t, [k, 1, 2, 3, 4]))
            .await
            .expect("step");
    }
    let snap = snapshot_of(&mut ca, &mid, &o).await;
    let want = ca
        .step(step_req(&mid, &t, [0, 0, 0, 0, 0]))
        .await
        .expect("step")
        .into_inner();
    // the same match (seed, worlds, config) on a server of the same key continues it
    let (mid_b, t_b, o_b) = client_vs_scripted(&mut cb, 3).await;
    cb.restore(restore_req(&mid_b, &o_b, snap.clone()))
        .await
        .expect("same key: accepted");
    let got = cb
        .step(step_req(&mid_b, &t_b, [0, 0, 0, 0, 0]))
        .await
        .expect("step")
        .into_inner();
    assert_eq!(got, want, "the restored match continues bit for bit");
    // a server with a key of its own refuses it
    let (mid_o, _, o_o) = client_vs_scripted(&mut co, 3).await;
    let err = co
        .restore(restore_req(&mid_o, &o_o, snap))
        .await
        .expect_err("another key: refused");
    assert_eq!(err.code(), Code::InvalidArgument);
    a.stop().await;
    b.stop().await;
    other.stop().await;
}
