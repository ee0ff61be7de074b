//! Limits that hold across connections, on both of the coordinator's ports (gRPC and the
//! dashboard), so that no number of strangers' sockets or slow bodies can starve the workers
//! and admins already being served.
//!
//! - **One table of open connections** ([`Conns`]) shared by both ports, capped at
//!   [`LimitsConfig::connections_max`] and below the process's open-file limit (less
//!   [`LimitsConfig::file_descriptors_reserved`] for the store, logs and replays). A connection
//!   is *authenticated* once it has made a call with a valid token; it is *idle* while no call of
//!   it is in flight.
//! - **Admission** ([`Conns::admit`]): a new connection over the global cap, or over
//!   [`LimitsConfig::peer_unauthenticated_max`] unauthenticated ones from its address, closes
//!   the longest-idle unauthenticated connection (of that peer, for the per-peer cap) to make
//!   room; when every connection is authenticated or busy, the new one is refused. Workers and
//!   admins mid-call are never evicted, and a flood cannot keep a newcomer out.
//! - **Timeouts** (a sweep every [`SWEEP_MS`]): a connection that has not begun a call within
//!   [`LimitsConfig::handshake_timeout_ms`], or an unauthenticated one idle for
//!   [`LimitsConfig::unauthenticated_idle_ms`], is closed.
//! - **The accept loop** ([`Incoming`]) backs off when accept fails (EMFILE, ENFILE, ENOBUFS)
//!   instead of spinning, from [`ACCEPT_BACKOFF_MS_MIN`] doubling to [`ACCEPT_BACKOFF_MS_MAX`].
//! - **Unauthenticated bodies** ([`OpenBodies`]): every byte of a body a call sends without a
//!   token is counted against one budget for the whole process
//!   ([`LimitsConfig::open_bodies_bytes_max`]) until the call is done with it; a call that would
//!   overdraw it fails with RESOURCE_EXHAUSTED. Each such body is also capped at
//!   [`LimitsConfig::open_call_bytes_max`].

use std::collections::HashMap;
use std::io;
use std::net::{IpAddr, SocketAddr};
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

use crate::config::LimitsConfig;

/// How often open connections are checked against the timeouts (ms).
pub const SWEEP_MS: u64 = 1_000;
/// First pause after a failed accept (ms).
pub const ACCEPT_BACKOFF_MS_MIN: u64 = 5;
/// Longest pause after repeated failed accepts (ms): 1 s, as Go's net/http and hyper's
/// examples use.
pub const ACCEPT_BACKOFF_MS_MAX: u64 = 1_000;

/// Which port a connection came in on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    /// The gRPC services.
    Grpc,
    /// The HTTP dashboard.
    Http,
}

impl Port {
    fn as_str(self) -> &'static str {
        match self {
            Port::Grpc => "grpc",
            Port::Http => "http",
        }
    }
}

/// One open connection as the limits see it (shared by its socket and the calls made on it).
#[derive(Debug)]
pub struct Conn {
    id: u64,
    peer: IpAddr,
    port: Port,
    opened: Instant,
    authenticated: AtomicBool,
    calls_started: AtomicU64,
    in_flight: AtomicU32,
    /// Milliseconds since `opened` of the last call's start or end.
    last_active_ms: AtomicU64,
    closing: AtomicBool,
    waker: Mutex<Option<Waker>>,
}

impl Conn {
    fn new(id: u64, peer: IpAddr, port: Port) -> Self {
        Self {
            id,
            peer,
            port,
            opened: Instant::now(),
            authenticated: AtomicBool::new(false),
            calls_started: AtomicU64::new(0),
            in_flight: AtomicU32::new(0),
            last_active_ms: AtomicU64::new(0),
            closing: AtomicBool::new(false),
            waker: Mutex::new(None),
        }
    }

    /// The peer's address.
    pub fn peer(&self) -> IpAddr {
        self.peer
    }

    /// The port it came in on.
    pub fn port(&self) -> Port {
        self.port
    }

    /// Marks the connection as one a valid token was seen on: never evicted, no idle timeout.
    pub fn authenticate(&self) {
        self.authenticated.store(true, Ordering::Relaxed);
    }

    /// Whether a valid token was seen on it.
    pub fn is_authenticated(&self) -> bool {
        self.authenticated.load(Ordering::Relaxed)
    }

    /// Counts a call in flight until the guard is dropped (keep it with the response body).
    pub fn begin_call(self: &Arc<Self>) -> CallGuard {
        self.calls_started.fetch_add(1, Ordering::Relaxed);
        self.in_flight.fetch_add(1, Ordering::Relaxed);
        self.touch();
        CallGuard(Arc::clone(self))
    }

    fn touch(&self) {
        let ms = self.opened.elapsed().as_millis() as u64;
        self.last_active_ms.store(ms, Ordering::Relaxed);
    }

    /// Milliseconds since the last call began or ended (or since opening, before any).
    fn idle_ms(&self, now: Instant) -> u64 {
        let at = self.opened + Duration::from_millis(self.last_active_ms.load(Ordering::Relaxed));
        now.saturating_duration_since(at).as_millis() as u64
    }

    fn evictable(&self) -> bool {
        !self.is_authenticated() && self.in_flight.load(Ordering::Relaxed) == 0
    }

    /// Closes the socket: its next read or write fails, and the server drops it.
    fn close(&self) {
        self.closing.store(true, Ordering::Release);
        if let Some(w) = self.waker.lock().ok().and_then(|mut w| w.take()) {
            w.wake();
        }
    }
}

/// A call in flight on a [`Conn`]; dropping it ends the call.
#[derive(Debug)]
pub struct CallGuard(Arc<Conn>);

impl Drop for CallGuard {
    fn drop(&mut self) {
        self.0.in_flight.fetch_sub(1, Ordering::Relaxed);
        self.0.touch();
    }
}

/// Why the limits closed or refused connections, for the logs and metrics.
#[derive(Debug, Default)]
struct Counters {
    refused: AtomicU64,
    evicted: AtomicU64,
    timed_out: AtomicU64,
    accept_errors: AtomicU64,
}

/// The table of open connections on both ports. See the module documentation.
#[derive(Debug)]
pub struct Conns {
    open: Mutex<HashMap<u64, Arc<Conn>>>,
    next_id: AtomicU64,
    cap: usize,
    limits: LimitsConfig,
    counters: Counters,
    bodies: Arc<Semaphore>,
}

/// What [`Conns::admit`] decided.
enum Admission {
    Admitted(Arc<Conn>),
    Refused(&'static str),
}

impl Conns {
    /// A table for `limits`, with the cap lowered below the process's open-file limit (raised
    /// to its hard limit first where the soft one is lower).
    pub fn new(limits: &LimitsConfig) -> Arc<Self> {
        let files = raise_open_file_limit();
        let cap = match files {
            Some(n) => limits
                .connections_max
                .min(n.saturating_sub(limits.file_descriptors_reserved as u64) as usize)
                .max(1),
            None => limits.connections_max,
        };
        if cap < limits.connections_max {
            tracing::info!(
                open_file_limit = files,
                connections_max = cap,
                "open connections capped below the open-file limit"
            );
        }
        Arc::new(Self {
            open: Mutex::new(HashMap::new()),
            next_id: AtomicU64::new(0),
            cap,
            limits: *limits,
            counters: Counters::default(),
            bodies: Arc::new(Semaphore::new(
                limits.open_bodies_bytes_max.min(Semaphore::MAX_PERMITS),
            )),
        })
    }

    /// The effective cap on open connections (both ports).
    pub fn cap(&self) -> usize {
        self.cap
    }

    /// Connections open now (both ports).
    pub fn open(&self) -> usize {
        self.open.lock().map(|o| o.len()).unwrap_or(0)
    }

    /// Connections refused, evicted, timed out, and failed accepts since start.
    pub fn counts(&self) -> (u64, u64, u64, u64) {
        let c = &self.counters;
        (
            c.refused.load(Ordering::Relaxed),
            c.evicted.load(Ordering::Relaxed),
            c.timed_out.load(Ordering::Relaxed),
            c.accept_errors.load(Ordering::Relaxed),
        )
    }

    /// The budget of unauthenticated body bytes.
    pub fn open_bodies(&self) -> OpenBodies {
        OpenBodies {
            budget: Arc::clone(&self.bodies),
            call_bytes_max: self.limits.open_call_bytes_max,
        }
    }

    fn admit(&self, peer: IpAddr, port: Port) -> Admission {
        let Ok(mut open) = self.open.lock() else {
            return Admission::Refused("the connection table is poisoned");
        };
        let peer_unauthenticated = open
            .values()
            .filter(|c| c.peer == peer && !c.is_authenticated())
            .count();
        let now = Instant::now();
        let longest_idle = |open: &HashMap<u64, Arc<Conn>>, of_peer: bool| {
            open.values()
                .filter(|c| c.evictable() && (!of_peer || c.peer == peer))
                .max_by_key(|c| c.idle_ms(now))
                .map(|c| c.id)
        };
        for (over, of_peer, why) in [
            (
                peer_unauthenticated >= self.limits.peer_unauthenticated_max,
                true,
                "the peer's unauthenticated connections are at their cap",
            ),
            (
                open.len() >= self.cap,
                false,
                "open connections are at their cap",
            ),
        ] {
            if !over {
                continue;
            }
            match longest_idle(&open, of_peer) {
                Some(id) => {
                    if let Some(c) = open.remove(&id) {
                        c.close();
                        self.counters.evicted.fetch_add(1, Ordering::Relaxed);
                    }
                }
                None => {
                    self.counters.refused.fetch_add(1, Ordering::Relaxed);
                    return Admission::Refused(why);
                }
            }
        }
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let conn = Arc::new(Conn::new(id, peer, port));
        open.insert(id, Arc::clone(&conn));
        Admission::Admitted(conn)
    }

    fn remove(&self, id: u64) {
        if let Ok(mut open) = self.open.lock() {
            open.remove(&id);
        }
    }

    /// Closes the connections past their timeouts; returns how many.
    pub fn sweep(&self) -> usize {
        let now = Instant::now();
        let Ok(mut open) = self.open.lock() else {
            return 0;
        };
        let l = &self.limits;
        let expired: Vec<u64> = open
            .values()
            .filter(|c| {
                let silent = c.calls_started.load(Ordering::Relaxed) == 0
                    && now.duration_since(c.opened).as_millis() as u64 >= l.handshake_timeout_ms;
                let idle = c.evictable() && c.idle_ms(now) >= l.unauthenticated_idle_ms;
                !c.is_authenticated() && (silent || idle)
            })
            .map(|c| c.id)
            .collect();
        for id in &expired {
            if let Some(c) = open.remove(id) {
                c.close();
            }
        }
        self.counters
            .timed_out
            .fetch_add(expired.len() as u64, Ordering::Relaxed);
        expired.len()
    }

    /// Sweeps every [`SWEEP_MS`] until dropped (spawn it).
    pub async fn sweep_loop(self: Arc<Self>) {
        let mut tick = tokio::time::interval(Duration::from_millis(SWEEP_MS));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let n = self.sweep();
            if n > 0 {
                tracing::debug!(closed = n, "connections past their timeouts closed");
            }
        }
    }

    /// Accepts from `listener` under these limits: a stream of admitted sockets for tonic's
    /// `serve_with_incoming`, or an axum [`axum::serve::Listener`].
    pub fn incoming(self: &Arc<Self>, listener: TcpListener, port: Port) -> Incoming {
        Incoming {
            listener,
            conns: Arc::clone(self),
            port,
            backoff_ms: 0,
            pause: None,
        }
    }

    /// One accepted socket through admission: `None` when refused (the socket is dropped,
    /// which closes it).
    fn guard(self: &Arc<Self>, stream: TcpStream, addr: SocketAddr, port: Port) -> Option<Guarded> {
        match self.admit(addr.ip(), port) {
            Admission::Admitted(conn) => {
                if let Err(e) = stream.set_nodelay(true) {
                    // Small replies must not wait for the client's delayed ACK (Nagle).
                    tracing::warn!(error = %e, "TCP_NODELAY not set");
                }
                Some(Guarded {
                    io: stream,
                    conn,
                    conns: Arc::clone(self),
                })
            }
            Admission::Refused(why) => {
                tracing::debug!(peer = %addr, port = port.as_str(), why, "connection refused");
                None
            }
        }
    }
}

/// Raises the soft open-file limit to the hard one; returns the limit in force (None where it
/// cannot be read).
#[allow(unsafe_code)]
fn raise_open_file_limit() -> Option<u64> {
    #[cfg(unix)]
    {
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit and setrlimit read and write the one struct passed.
        unsafe {
            if libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) != 0 {
                return None;
            }
            if lim.rlim_cur < lim.rlim_max {
                let raised = libc::rlimit {
                    rlim_cur: lim.rlim_max,
                    rlim_max: lim.rlim_max,
                };
                if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                    lim.rlim_cur = lim.rlim_max;
                }
            }
        }
        // rlim_t is u64 on Linux, not on every unix.
        #[allow(clippy::unnecessary_cast)]
        Some(lim.rlim_cur as u64)
    }
    #[cfg(not(unix))]
    {
        None
    }
}

/// The admitted sockets of one port (see [`Conns::incoming`]).
#[derive(Debug)]
pub struct Incoming {
    listener: TcpListener,
    conns: Arc<Conns>,
    port: Port,
    backoff_ms: u64,
    pause: Option<Pin<Box<tokio::time::Sleep>>>,
}

impl Incoming {
    fn on_accept_error(&mut self, e: &io::Error) {
        self.conns
            .counters
            .accept_errors
            .fetch_add(1, Ordering::Relaxed);
        self.backoff_ms = (self.backoff_ms * 2).clamp(ACCEPT_BACKOFF_MS_MIN, ACCEPT_BACKOFF_MS_MAX);
        if self.backoff_ms >= ACCEPT_BACKOFF_MS_MAX {
            tracing::warn!(error = %e, port = self.port.as_str(), pause_ms = self.backoff_ms, "accept keeps failing; backing off");
        } else {
            tracing::debug!(error = %e, port = self.port.as_str(), pause_ms = self.backoff_ms, "accept failed; backing off");
        }
        self.pause = Some(Box::pin(tokio::time::sleep(Duration::from_millis(
            self.backoff_ms,
        ))));
    }

    fn poll_admitted(&mut self, cx: &mut Context<'_>) -> Poll<Guarded> {
        loop {
            if let Some(p) = self.pause.as_mut() {
                std::task::ready!(p.as_mut().poll(cx));
                self.pause = None;
            }
            match std::task::ready!(self.listener.poll_accept(cx)) {
                Ok((stream, addr)) => {
                    self.backoff_ms = 0;
                    if let Some(g) = self.conns.guard(stream, addr, self.port) {
                        return Poll::Ready(g);
                    }
                }
                Err(e) => self.on_accept_error(&e),
            }
        }
    }
}

use std::future::Future as _;

impl tokio_stream::Stream for Incoming {
    type Item = io::Result<Guarded>;
    fn poll_next(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<Self::Item>> {
        self.poll_admitted(cx).map(|g| Some(Ok(g)))
    }
}

impl axum::serve::Listener for Incoming {
    type Io = Guarded;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Guarded, SocketAddr) {
        let g = std::future::poll_fn(|cx| self.poll_admitted(cx)).await;
        let addr =
            g.io.peer_addr()
                .unwrap_or_else(|_| SocketAddr::new(g.conn.peer, 0));
        (g, addr)
    }

    fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }
}

/// An admitted socket: reads and writes fail once its connection is closed by the limits, and
/// dropping it frees its place in the table.
#[derive(Debug)]
pub struct Guarded {
    io: TcpStream,
    conn: Arc<Conn>,
    conns: Arc<Conns>,
}

impl Guarded {
    /// Its connection's state.
    pub fn conn(&self) -> &Arc<Conn> {
        &self.conn
    }

    fn closed(&self, cx: &Context<'_>) -> Option<io::Error> {
        if self.conn.closing.load(Ordering::Acquire) {
            return Some(io::Error::new(
                io::ErrorKind::ConnectionAborted,
                "closed by the connection limits",
            ));
        }
        if let Ok(mut w) = self.conn.waker.lock()
            && !w.as_ref().is_some_and(|w| w.will_wake(cx.waker()))
        {
            *w = Some(cx.waker().clone());
        }
        None
    }
}

impl Drop for Guarded {
    fn drop(&mut self) {
        self.conns.remove(self.conn.id);
    }
}

impl AsyncRead for Guarded {
    fn poll_read(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        if let Some(e) = self.closed(cx) {
            return Poll::Ready(Err(e));
        }
        Pin::new(&mut self.io).poll_read(cx, buf)
    }
}

impl AsyncWrite for Guarded {
    fn poll_write(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        if self.conn.closing.load(Ordering::Acquire) {
            return Poll::Ready(Err(io::ErrorKind::ConnectionAborted.into()));
        }
        Pin::new(&mut self.io).poll_write(cx, buf)
    }

    fn poll_flush(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.io).poll_flush(cx)
    }

    fn poll_shutdown(mut self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.io).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        if self.conn.closing.load(Ordering::Acquire) {
            return Poll::Ready(Err(io::ErrorKind::ConnectionAborted.into()));
        }
        Pin::new(&mut self.io).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.io.is_write_vectored()
    }
}

impl tonic::transport::server::Connected for Guarded {
    type ConnectInfo = Arc<Conn>;
    fn connect_info(&self) -> Arc<Conn> {
        Arc::clone(&self.conn)
    }
}

/// A dashboard request's connection (axum's connect info).
#[derive(Debug, Clone)]
pub struct ConnInfo(pub Arc<Conn>);

impl axum::extract::connect_info::Connected<axum::serve::IncomingStream<'_, Incoming>>
    for ConnInfo
{
    fn connect_info(stream: axum::serve::IncomingStream<'_, Incoming>) -> Self {
        ConnInfo(Arc::clone(stream.io().conn()))
    }
}

/// The connection a gRPC call came on (plain or TLS), from its request's extensions.
pub fn conn_of<B>(req: &http::Request<B>) -> Option<&Arc<Conn>> {
    req.extensions().get::<Arc<Conn>>().or_else(|| {
        req.extensions()
            .get::<tonic::transport::server::TlsConnectInfo<Arc<Conn>>>()
            .map(|t| t.get_ref())
    })
}

/// The process-wide budget of unauthenticated body bytes (see the module documentation).
#[derive(Debug, Clone)]
pub struct OpenBodies {
    budget: Arc<Semaphore>,
    call_bytes_max: usize,
}

impl OpenBodies {
    /// `body`, failing with RESOURCE_EXHAUSTED past the per-call cap or when the shared budget
    /// cannot hold its next frame; its bytes are held against the budget until it is dropped.
    pub fn wrap(&self, body: tonic::body::Body) -> tonic::body::Body {
        tonic::body::Body::new(BudgetedBody {
            inner: body,
            budget: Arc::clone(&self.budget),
            held: None,
            bytes: 0,
            call_bytes_max: self.call_bytes_max,
        })
    }
}

struct BudgetedBody {
    inner: tonic::body::Body,
    budget: Arc<Semaphore>,
    held: Option<OwnedSemaphorePermit>,
    bytes: usize,
    call_bytes_max: usize,
}

impl http_body::Body for BudgetedBody {
    type Data = bytes::Bytes;
    type Error = tonic::Status;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<http_body::Frame<Self::Data>, Self::Error>>> {
        let this = &mut *self;
        let frame = match std::task::ready!(Pin::new(&mut this.inner).poll_frame(cx)) {
            None => return Poll::Ready(None),
            Some(Err(e)) => return Poll::Ready(Some(Err(e))),
            Some(Ok(f)) => f,
        };
        if let Some(data) = frame.data_ref() {
            let n = data.len();
            this.bytes += n;
            if this.bytes > this.call_bytes_max {
                return Poll::Ready(Some(Err(tonic::Status::resource_exhausted(format!(
                    "a call without a token may send at most {} bytes",
                    this.call_bytes_max
                )))));
            }
            let permits = u32::try_from(n).unwrap_or(u32::MAX);
            match Arc::clone(&this.budget).try_acquire_many_owned(permits) {
                Ok(p) => match this.held.as_mut() {
                    Some(h) => h.merge(p),
                    None => this.held = Some(p),
                },
                Err(_) => {
                    return Poll::Ready(Some(Err(tonic::Status::resource_exhausted(
                        "the server's budget for bodies of calls without a token is spent; retry later",
                    ))));
                }
            }
        }
        Poll::Ready(Some(Ok(frame)))
    }

    fn is_end_stream(&self) -> bool {
        self.inner.is_end_stream()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        self.inner.size_hint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> LimitsConfig {
        LimitsConfig {
            connections_max: 4,
            peer_unauthenticated_max: 3,
            ..LimitsConfig::default()
        }
    }

    fn admitted(a: Admission) -> Arc<Conn> {
        match a {
            Admission::Admitted(c) => c,
            Admission::Refused(why) => panic!("refused: {why}"),
        }
    }

    #[test]
    fn a_full_table_evicts_the_longest_idle_stranger_and_never_a_worker() {
        let conns = Conns::new(&limits());
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        let worker = admitted(conns.admit(b, Port::Grpc));
        worker.authenticate();
        let busy = admitted(conns.admit(b, Port::Grpc));
        let _call = busy.begin_call();
        let idle1 = admitted(conns.admit(a, Port::Grpc));
        std::thread::sleep(Duration::from_millis(5));
        let idle2 = admitted(conns.admit(a, Port::Grpc));
        // Full (4): the next evicts the longest idle (idle1), not the worker or the busy one.
        let _c5 = admitted(conns.admit(b, Port::Http));
        assert!(idle1.closing.load(Ordering::Acquire));
        assert!(!idle2.closing.load(Ordering::Acquire));
        assert!(!worker.closing.load(Ordering::Acquire) && !busy.closing.load(Ordering::Acquire));
        assert_eq!(conns.open(), 4);
    }

    #[test]
    fn a_peer_at_its_cap_evicts_its_own_longest_idle() {
        let conns = Conns::new(&LimitsConfig {
            connections_max: 100,
            peer_unauthenticated_max: 2,
            ..LimitsConfig::default()
        });
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        let b1 = admitted(conns.admit(b, Port::Grpc));
        std::thread::sleep(Duration::from_millis(5));
        let a1 = admitted(conns.admit(a, Port::Grpc));
        std::thread::sleep(Duration::from_millis(5));
        let a2 = admitted(conns.admit(a, Port::Http));
        let _a3 = admitted(conns.admit(a, Port::Grpc));
        assert!(a1.closing.load(Ordering::Acquire), "a's longest idle");
        assert!(!a2.closing.load(Ordering::Acquire) && !b1.closing.load(Ordering::Acquire));
        assert_eq!(conns.open(), 3);
    }

    #[test]
    fn when_every_connection_is_a_worker_or_busy_the_newcomer_is_refused() {
        let conns = Conns::new(&limits());
        let ip: IpAddr = "10.0.0.1".parse().unwrap();
        let held: Vec<_> = (0..4)
            .map(|_| {
                let c = admitted(conns.admit(ip, Port::Grpc));
                c.authenticate();
                c
            })
            .collect();
        assert!(matches!(conns.admit(ip, Port::Grpc), Admission::Refused(_)));
        assert!(held.iter().all(|c| !c.closing.load(Ordering::Acquire)));
        assert_eq!(conns.counts().0, 1);
    }

    #[test]
    fn silent_and_idle_strangers_time_out_and_workers_do_not() {
        let conns = Conns::new(&LimitsConfig {
            handshake_timeout_ms: 0,
            unauthenticated_idle_ms: 0,
            ..LimitsConfig::default()
        });
        let ip: IpAddr = "10.0.0.1".parse().unwrap();
        let silent = admitted(conns.admit(ip, Port::Grpc));
        let worker = admitted(conns.admit(ip, Port::Grpc));
        worker.authenticate();
        let busy = admitted(conns.admit(ip, Port::Grpc));
        let call = busy.begin_call();
        assert_eq!(conns.sweep(), 1);
        assert!(silent.closing.load(Ordering::Acquire));
        assert!(!worker.closing.load(Ordering::Acquire) && !busy.closing.load(Ordering::Acquire));
        drop(call);
        assert_eq!(conns.sweep(), 1, "idle once its call ended");
        assert!(busy.closing.load(Ordering::Acquire));
    }
}
