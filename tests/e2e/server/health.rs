//! Health checking and reflection.

use crate::support::*;

use super::*;

/// Asks the reflection service of generated module `$pb` (tonic_reflection's `v1` or
/// `v1alpha`: the same messages, one module each) over `$channel` to list its services, and
/// checks that soccer.v1.Soccer is among them; `$what` names that service in the failures.
macro_rules! assert_reflection_lists_soccer {
    ($($pb:ident)::+, $channel:expr, $what:literal) => {{
        use $($pb)::+ as refl;
        let req = refl::ServerReflectionRequest {
            host: String::new(),
            message_request: Some(refl::server_reflection_request::MessageRequest::ListServices(
                String::new(),
            )),
        };
        let resp = refl::server_reflection_client::ServerReflectionClient::new($channel)
            .server_reflection_info(tokio_stream::iter(vec![req]))
            .await
            .expect($what)
            .into_inner()
            .message()
            .await
            .expect("answer")
            .expect("one message");
        match resp.message_response {
            Some(refl::server_reflection_response::MessageResponse::ListServicesResponse(l)) => {
                assert!(
                    l.service.iter().any(|s| s.name == "soccer.v1.Soccer"),
                    "{:?}",
                    l.service
                );
            }
            other => panic!("unexpected {} answer {other:?}", $what),
        }
    }};
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_checking_and_reflection_answer() {
    use tonic_health::pb::health_client::HealthClient;
    let server = TestServer::default().await;
    let channel = tonic::transport::Channel::from_shared(format!("http://{}", server.addr))
        .expect("uri")
        .connect()
        .await
        .expect("connect");
    assert_serving(&mut HealthClient::new(channel.clone())).await;
    assert_reflection_lists_soccer!(tonic_reflection::pb::v1, channel.clone(), "reflection");
    // the older v1alpha service too (grpcurl, Python's grpcio-reflection speak it)
    assert_reflection_lists_soccer!(tonic_reflection::pb::v1alpha, channel, "v1alpha reflection");
    server.stop().await;
}
