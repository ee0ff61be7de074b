//! The gate in front of every service: a call's token is checked from its headers before a byte
//! of its body is decoded, and a call that needs no token may send at most the general message
//! limit. Without it, LeagueService (whose AddPlayer may carry a 64 MiB checkpoint) would decode
//! that much for anyone before its handler looked at the token.
//!
//! It also tells the connection limits ([`crate::conns`]) about each call: a call is in flight
//! on its connection until its response body ends, and a valid token marks the connection
//! authenticated. Bodies of calls without a token are held against the process-wide budget
//! ([`crate::conns::OpenBodies`]).
//!
//! The handlers still check the token themselves (a call reaching a service without the gate,
//! as in a test, is not let through).

use std::sync::Arc;
use std::task::{Context, Poll};

use http_body_util::BodyExt;
use tonic::body::Body;

use crate::auth::{Role, Tokens};
use crate::conns::OpenBodies;

/// The role a gRPC method (its request path) needs, or None for the calls anyone may make
/// (LeagueService's reads, health, reflection).
pub fn role_of(path: &str) -> Option<Role> {
    let (service, method) = path.strip_prefix('/')?.split_once('/')?;
    match service {
        "tt.league.v1.WorkerService" => Some(Role::Worker),
        "tt.league.v1.LearnerService" => Some(Role::Learner),
        "tt.league.v1.LeagueService" => match method {
            "AddPlayer" | "RetirePlayer" | "Evaluate" => Some(Role::Admin),
            _ => None,
        },
        _ => None,
    }
}

/// The tower layer of [`Gate`].
#[derive(Debug, Clone)]
pub struct GateLayer {
    tokens: Arc<Tokens>,
    open_bodies: OpenBodies,
}

impl GateLayer {
    /// A gate checking `tokens`, holding the bodies of calls that need none to `open_bodies`.
    pub fn new(tokens: Arc<Tokens>, open_bodies: OpenBodies) -> Self {
        Self {
            tokens,
            open_bodies,
        }
    }
}

impl<S> tower_layer::Layer<S> for GateLayer {
    type Service = Gate<S>;
    fn layer(&self, inner: S) -> Gate<S> {
        Gate {
            inner,
            layer: self.clone(),
        }
    }
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Gate<S> {
    inner: S,
    layer: GateLayer,
}

type BoxFuture<T> = std::pin::Pin<Box<dyn std::future::Future<Output = T> + Send>>;

impl<S> tower_service::Service<http::Request<Body>> for Gate<S>
where
    S: tower_service::Service<http::Request<Body>, Response = http::Response<Body>>,
    S::Future: Send + 'static,
{
    type Response = http::Response<Body>;
    type Error = S::Error;
    type Future = BoxFuture<Result<Self::Response, Self::Error>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Self::Error>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, req: http::Request<Body>) -> Self::Future {
        let conn = crate::conns::conn_of(&req).cloned();
        let call = conn.as_ref().map(|c| c.begin_call());
        let req = match role_of(req.uri().path()) {
            Some(role) => {
                if let Err(status) = self.layer.tokens.check_headers(req.headers(), role) {
                    tracing::debug!(path = req.uri().path(), code = ?status.code(), "refused at the gate");
                    return Box::pin(async move { Ok(status.into_http()) });
                }
                if let Some(c) = &conn {
                    c.authenticate();
                }
                req
            }
            // A body past its limits ends the stream with RESOURCE_EXHAUSTED, which the codec
            // reports as the call's status; the handler never sees the message.
            None => req.map(|b| self.layer.open_bodies.wrap(b)),
        };
        let fut = self.inner.call(req);
        Box::pin(async move {
            let resp = fut.await?;
            // The call is in flight until its body (a server stream's messages) ends.
            Ok(match call {
                Some(call) => resp.map(|b| {
                    Body::new(b.map_frame(move |f| {
                        let _in_flight = &call;
                        f
                    }))
                }),
                None => resp,
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_write_needs_its_role_and_reads_need_none() {
        let cases = [
            ("/tt.league.v1.WorkerService/Register", Some(Role::Worker)),
            (
                "/tt.league.v1.WorkerService/FetchCheckpoint",
                Some(Role::Worker),
            ),
            (
                "/tt.league.v1.LearnerService/PublishVersion",
                Some(Role::Learner),
            ),
            ("/tt.league.v1.LeagueService/AddPlayer", Some(Role::Admin)),
            (
                "/tt.league.v1.LeagueService/RetirePlayer",
                Some(Role::Admin),
            ),
            ("/tt.league.v1.LeagueService/Evaluate", Some(Role::Admin)),
            ("/tt.league.v1.LeagueService/GetRatings", None),
            ("/tt.league.v1.LeagueService/WatchEvents", None),
            ("/grpc.health.v1.Health/Check", None),
            ("not a path", None),
        ];
        for (path, role) in cases {
            assert_eq!(role_of(path), role, "{path}");
        }
    }
}
