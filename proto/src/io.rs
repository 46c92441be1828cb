//! [`CoalescedIo`]: a TCP stream that gathers what HTTP/2 writes and sends it in as few
//! writes as it can, on both ends of this repo's connections: the server wraps every
//! accepted connection in it, the Rust clients connect over it (`crate::channel`). On
//! loopback each write wakes the other side, so a call's cost counts its writes
//! (docs/server.md, "Where a unary call's time goes").
//!
//! - Everything written is held until a flush, which sends it in one write; and the stream
//!   does not offer vectored writes, so h2 copies a DATA payload under 1 KiB into its frame
//!   buffer instead of chaining it (a chained frame must be written out before the next is
//!   encoded): a unary answer's headers, message and trailers leave in one write, not two.
//! - A client's stream also holds back a flush that would send a request's HEADERS frame
//!   without its body, for one turn of the scheduler: hyper's client sends a unary call's
//!   HEADERS before the body has flow-control capacity (h2 grants it only once the
//!   connection task has opened the stream), so the DATA frame, ready a turn later, now goes
//!   out with the headers.

use std::io;
use std::pin::Pin;
use std::task::{Context, Poll};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::TcpStream;

/// Writes larger than this are not held back (nothing to gain, and a copy to pay).
const HOLD_LIMIT: usize = 64 << 10;

/// What an HTTP/2 client sends first, before its frames.
const PREFACE: &[u8] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";

/// Whether `bytes`, whole HTTP/2 frames (after the preface, if it starts with it), end with a
/// HEADERS frame that does not end its stream: a request whose body is still to come.
fn ends_with_open_headers(bytes: &[u8]) -> bool {
    const HEADERS: u8 = 0x1;
    const END_STREAM: u8 = 0x1;
    let mut at = if bytes.starts_with(PREFACE) {
        PREFACE.len()
    } else {
        0
    };
    let mut last = None;
    while at + 9 <= bytes.len() {
        let len = u32::from_be_bytes([0, bytes[at], bytes[at + 1], bytes[at + 2]]) as usize;
        last = Some((bytes[at + 3], bytes[at + 4]));
        at += 9 + len;
    }
    at == bytes.len() && matches!(last, Some((HEADERS, flags)) if flags & END_STREAM == 0)
}

/// A TCP stream that holds what is written until a flush; on a client's, a flush that would
/// send a request's HEADERS frame without its body yields once to the other ready tasks (the
/// body's, which then adds the DATA frame) and asks to be polled again, and the next flush
/// sends both.
#[derive(Debug)]
pub struct CoalescedIo {
    io: TcpStream,
    held: Vec<u8>,
    mode: Mode,
    /// The first flush of `held` has yielded.
    yielded: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// Hold writes until a flush; hold back a flush of a request's HEADERS without its body.
    Client,
    /// Hold writes until a flush.
    Server,
    /// The TCP stream as it is (what the benchmark compares against).
    Plain,
}

impl CoalescedIo {
    /// A client's end: requests' headers wait a turn for their bodies.
    pub fn client(io: TcpStream) -> Self {
        Self::with(io, Mode::Client)
    }

    /// A server's end: every flush writes at once.
    pub fn server(io: TcpStream) -> Self {
        Self::with(io, Mode::Server)
    }

    /// The TCP stream as it is, vectored writes and all: nothing held (benchmarks compare).
    pub fn plain(io: TcpStream) -> Self {
        Self::with(io, Mode::Plain)
    }

    fn with(io: TcpStream, mode: Mode) -> Self {
        CoalescedIo {
            io,
            held: Vec::new(),
            mode,
            yielded: false,
        }
    }

    /// Writes out what is held; Pending while the socket is full.
    fn poll_drain(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while !self.held.is_empty() {
            let n = std::task::ready!(Pin::new(&mut self.io).poll_write(cx, &self.held))?;
            if n == 0 {
                return Poll::Ready(Err(io::ErrorKind::WriteZero.into()));
            }
            self.held.drain(..n);
        }
        Poll::Ready(Ok(()))
    }
}

impl tonic::transport::server::Connected for CoalescedIo {
    type ConnectInfo = tonic::transport::server::TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.io.connect_info()
    }
}

impl AsyncRead for CoalescedIo {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.io).poll_read(cx, buf)
    }
}

impl AsyncWrite for CoalescedIo {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[u8],
    ) -> Poll<io::Result<usize>> {
        let this = &mut *self;
        if this.mode != Mode::Plain && this.held.len() + data.len() <= HOLD_LIMIT {
            this.held.extend_from_slice(data);
            return Poll::Ready(Ok(data.len()));
        }
        // a large write: what is held goes first, then this one straight to the socket
        std::task::ready!(this.poll_drain(cx))?;
        Pin::new(&mut this.io).poll_write(cx, data)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        if self.mode == Mode::Plain {
            return Pin::new(&mut self.io).poll_write_vectored(cx, bufs);
        }
        // as tokio's default: the first slice that is not empty
        let data = bufs
            .iter()
            .find(|b| !b.is_empty())
            .map_or(&[][..], |b| &**b);
        self.poll_write(cx, data)
    }

    fn is_write_vectored(&self) -> bool {
        // no: h2 then copies small DATA payloads into its frame buffer (module docs)
        self.mode == Mode::Plain && self.io.is_write_vectored()
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = &mut *self;
        if this.mode == Mode::Client && !this.yielded && ends_with_open_headers(&this.held) {
            this.yielded = true;
            cx.waker().wake_by_ref();
            return Poll::Pending;
        }
        std::task::ready!(this.poll_drain(cx))?;
        this.yielded = false;
        Pin::new(&mut this.io).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        let this = &mut *self;
        std::task::ready!(this.poll_drain(cx))?;
        Pin::new(&mut this.io).poll_shutdown(cx)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::task::Wake;

    use tokio::io::AsyncReadExt;

    use super::*;

    /// An HTTP/2 frame: `len` payload bytes of zeros.
    fn frame(kind: u8, flags: u8, len: usize) -> Vec<u8> {
        let mut f = (len as u32).to_be_bytes()[1..].to_vec();
        f.extend([kind, flags, 0, 0, 0, 1]);
        f.extend(std::iter::repeat_n(0, len));
        f
    }
    const HEADERS: u8 = 1;
    const DATA: u8 = 0;
    const SETTINGS: u8 = 4;
    const END_STREAM: u8 = 1;

    #[test]
    fn only_a_trailing_headers_frame_that_leaves_its_stream_open_is_held() {
        let open = frame(HEADERS, 0x4, 20);
        assert!(ends_with_open_headers(&open));
        assert!(ends_with_open_headers(
            &[PREFACE, &frame(SETTINGS, 0, 6), &open].concat()
        ));
        assert!(!ends_with_open_headers(
            &[PREFACE, &frame(SETTINGS, 0, 6)].concat()
        ));
        assert!(!ends_with_open_headers(&frame(
            HEADERS,
            0x4 | END_STREAM,
            20
        )));
        assert!(!ends_with_open_headers(
            &[&open[..], &frame(DATA, 0, 5)].concat()
        ));
        // not whole frames: written at once
        assert!(!ends_with_open_headers(&open[..open.len() - 1]));
        assert!(!ends_with_open_headers(&[]));
    }

    struct Flag(AtomicBool);
    impl Wake for Flag {
        fn wake(self: Arc<Self>) {
            self.0.store(true, Ordering::SeqCst);
        }
    }

    /// A connected pair: `wrap` of one end, and the other end as it is.
    async fn pair_with(wrap: fn(TcpStream) -> CoalescedIo) -> (CoalescedIo, TcpStream) {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let client = TcpStream::connect(listener.local_addr().unwrap());
        let (client, accepted) = tokio::join!(client, listener.accept());
        (wrap(client.unwrap()), accepted.unwrap().0)
    }

    async fn pair() -> (CoalescedIo, TcpStream) {
        pair_with(CoalescedIo::client).await
    }

    /// What the peer can read now, without waiting.
    fn readable_now(peer: &TcpStream) -> usize {
        let mut buf = [0u8; 1024];
        match peer.try_read(&mut buf) {
            Ok(n) => n,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => 0,
            Err(e) => panic!("{e}"),
        }
    }

    #[tokio::test]
    async fn a_request_s_headers_wait_one_turn_for_its_body_and_go_out_with_it() {
        let (mut io, mut peer) = pair().await;
        let flag = Arc::new(Flag(AtomicBool::new(false)));
        let waker = std::task::Waker::from(flag.clone());
        let mut cx = Context::from_waker(&waker);
        let headers = frame(HEADERS, 0x4, 30);
        let data = frame(DATA, END_STREAM, 12);
        assert!(matches!(
            Pin::new(&mut io).poll_write(&mut cx, &headers),
            Poll::Ready(Ok(n)) if n == headers.len()
        ));
        // the first flush yields, asks to be polled again, and sends nothing
        assert!(Pin::new(&mut io).poll_flush(&mut cx).is_pending());
        assert!(
            flag.0.load(Ordering::SeqCst),
            "the yielding flush wakes its task"
        );
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        assert_eq!(readable_now(&peer), 0, "the headers were held back");
        // the body comes, the next flush sends both
        let _ = Pin::new(&mut io).poll_write(&mut cx, &data);
        assert!(matches!(
            Pin::new(&mut io).poll_flush(&mut cx),
            Poll::Ready(Ok(()))
        ));
        let mut got = vec![0u8; headers.len() + data.len()];
        peer.read_exact(&mut got).await.unwrap();
        assert_eq!(got, [headers, data].concat());
    }

    #[tokio::test]
    async fn a_data_frame_and_a_large_write_go_out_at_once() {
        let (mut io, mut peer) = pair().await;
        let waker = std::task::Waker::noop();
        let mut cx = Context::from_waker(waker);
        let data = frame(DATA, 0, 100);
        let _ = Pin::new(&mut io).poll_write(&mut cx, &data);
        assert!(matches!(
            Pin::new(&mut io).poll_flush(&mut cx),
            Poll::Ready(Ok(()))
        ));
        let mut got = vec![0u8; data.len()];
        peer.read_exact(&mut got).await.unwrap();
        assert_eq!(got, data);
        // past the hold limit a write goes to the socket without waiting for a flush
        let big = vec![5u8; HOLD_LIMIT + 1];
        let sent = match Pin::new(&mut io).poll_write(&mut cx, &big) {
            Poll::Ready(Ok(n)) => n,
            other => panic!("{other:?}"),
        };
        assert!(sent > 0);
        let mut got = vec![0u8; sent];
        peer.read_exact(&mut got).await.unwrap();
        assert!(got.iter().all(|&b| b == 5));
    }

    #[tokio::test]
    async fn a_server_s_stream_sends_what_was_written_on_each_flush_in_one_write() {
        let (mut io, mut peer) = pair_with(CoalescedIo::server).await;
        let peer = &mut peer;
        let waker = std::task::Waker::noop();
        let mut cx = Context::from_waker(waker);
        assert!(!io.is_write_vectored(), "h2 copies small DATA payloads");
        let (headers, data, trailers) = (
            frame(HEADERS, 0x4, 20),
            frame(DATA, 0, 900),
            frame(HEADERS, 0x4 | END_STREAM, 3),
        );
        for f in [&headers, &data, &trailers] {
            assert!(matches!(
                Pin::new(&mut io).poll_write(&mut cx, f),
                Poll::Ready(Ok(n)) if n == f.len()
            ));
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        assert_eq!(readable_now(peer), 0, "nothing is written before the flush");
        // a server never holds back a flush, not even of headers that leave a stream open
        assert!(Pin::new(&mut io).poll_flush(&mut cx).is_ready());
        let mut got = vec![0u8; headers.len() + data.len() + trailers.len()];
        peer.read_exact(&mut got).await.unwrap();
        assert_eq!(got, [headers.clone(), data, trailers].concat());
        let _ = Pin::new(&mut io).poll_write(&mut cx, &headers);
        assert!(Pin::new(&mut io).poll_flush(&mut cx).is_ready());
        let mut got = vec![0u8; headers.len()];
        peer.read_exact(&mut got).await.unwrap();
        assert_eq!(got, headers);
    }

    #[tokio::test]
    async fn a_plain_stream_writes_through_and_offers_vectored_writes() {
        let (mut io, mut peer) = pair_with(CoalescedIo::plain).await;
        let peer = &mut peer;
        assert!(io.is_write_vectored());
        let headers = frame(HEADERS, 0x4, 20);
        let waker = std::task::Waker::noop();
        let mut cx = Context::from_waker(waker);
        assert!(Pin::new(&mut io).poll_write(&mut cx, &headers).is_ready());
        // no flush: already on the wire
        let mut got = vec![0u8; headers.len()];
        peer.read_exact(&mut got).await.unwrap();
        assert_eq!(got, headers);
    }
}
