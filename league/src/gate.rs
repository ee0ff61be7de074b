//! The gate in front of every service: a call's token is checked from its headers before a byte
//! of its body is decoded, and a call that needs no token may send at most the general message
//! limit. Without it, LeagueService (whose AddPlayer may carry a 64 MiB checkpoint) would decode
//! that much for anyone before its handler looked at the token.
//!
//! The handlers still check the token themselves (a call reaching a service without the gate,
//! as in a test, is not let through).

use std::sync::Arc;
use std::task::{Context, Poll};

use tonic::body::Body;

use crate::auth::{Role, Tokens};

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
    open_body_bytes_max: usize,
}

impl GateLayer {
    /// A gate checking `tokens`, limiting the bodies of calls that need none to
    /// `open_body_bytes_max` bytes.
    pub fn new(tokens: Arc<Tokens>, open_body_bytes_max: usize) -> Self {
        Self {
            tokens,
            open_body_bytes_max,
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
        let req = match role_of(req.uri().path()) {
            Some(role) => {
                if let Err(status) = self.layer.tokens.check_headers(req.headers(), role) {
                    tracing::debug!(path = req.uri().path(), code = ?status.code(), "refused at the gate");
                    return Box::pin(async move { Ok(status.into_http()) });
                }
                req
            }
            None => {
                // A body past the limit ends the stream with an error, which the codec reports
                // as the call's status; the handler never sees the message.
                let limit = self.layer.open_body_bytes_max;
                req.map(|b| Body::new(http_body_util::Limited::new(b, limit)))
            }
        };
        Box::pin(self.inner.call(req))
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
