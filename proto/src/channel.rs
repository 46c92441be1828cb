//! A tonic [`Channel`] over [`CoalescedIo`]: what this repo's Rust clients (the trainer's
//! remote back-end, the benchmarks) connect with, so that a unary request's headers and body
//! leave in one write.

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};

use hyper_util::rt::TokioIo;
use tokio::net::TcpStream;
use tonic::codegen::http::Uri;
use tonic::transport::{Channel, Endpoint};

use crate::io::CoalescedIo;

/// Opens a [`CoalescedIo`] to a `http://host:port` URI (no TLS), without Nagle's delay.
#[derive(Debug, Clone, Copy, Default)]
pub struct Connector;

impl tonic::codegen::Service<Uri> for Connector {
    type Response = TokioIo<CoalescedIo>;
    type Error = io::Error;
    type Future = Pin<Box<dyn Future<Output = io::Result<Self::Response>> + Send>>;

    fn poll_ready(&mut self, _: &mut Context<'_>) -> Poll<io::Result<()>> {
        Poll::Ready(Ok(()))
    }

    fn call(&mut self, uri: Uri) -> Self::Future {
        Box::pin(async move {
            let invalid = |why: String| io::Error::new(io::ErrorKind::InvalidInput, why);
            if uri.scheme_str() != Some("http") {
                return Err(invalid(format!(
                    "{uri}: only http:// is supported (no TLS)"
                )));
            }
            let host = uri
                .host()
                .ok_or_else(|| invalid(format!("{uri}: no host")))?
                .trim_start_matches('[')
                .trim_end_matches(']');
            let io = TcpStream::connect((host, uri.port_u16().unwrap_or(80))).await?;
            io.set_nodelay(true)?;
            Ok(TokioIo::new(CoalescedIo::client(io)))
        })
    }
}

/// Connects to `url` (`http://host:port`) over a [`CoalescedIo`].
pub async fn connect(url: impl Into<String>) -> Result<Channel, tonic::transport::Error> {
    Endpoint::from_shared(url.into())?
        .connect_with_connector(Connector)
        .await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn a_closed_port_or_a_tls_url_is_an_error_that_says_why() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        drop(listener);
        let err = connect(format!("http://127.0.0.1:{port}"))
            .await
            .unwrap_err();
        assert!(format!("{err:?}").contains("refused"), "{err:?}");
        let err = connect(format!("https://127.0.0.1:{port}"))
            .await
            .unwrap_err();
        assert!(format!("{err:?}").contains("only http://"), "{err:?}");
    }
}
