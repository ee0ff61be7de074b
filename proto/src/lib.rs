//! The league's protobuf API (`proto/tt/league/v1/league.proto`): messages and tonic clients and
//! servers for `LeagueService` (users), `WorkerService` (workers) and `LearnerService` (learners).
//! Only this crate knows protobuf; other crates convert at the edge.

#![allow(missing_debug_implementations)] // generated code
#![allow(clippy::all)] // generated code

/// Generated messages and services, package `tt.league.v1` (documented by the comments of
/// `league.proto`, which prost copies where it can).
#[allow(missing_docs)]
pub mod v1 {
    tonic::include_proto!("tt.league.v1");
}

/// Every player of a league (with every version of each), reading ListPlayers page by page.
pub async fn all_players(
    c: &mut v1::league_service_client::LeagueServiceClient<tonic::transport::Channel>,
    include_retired: bool,
) -> Result<v1::ListPlayersResponse, tonic::Status> {
    let mut out = v1::ListPlayersResponse::default();
    loop {
        let r = c
            .list_players(v1::ListPlayersRequest {
                include_retired,
                page_size: 1000,
                page_token: std::mem::take(&mut out.next_page_token),
            })
            .await?
            .into_inner();
        out.players.extend(r.players);
        out.versions.extend(r.versions);
        if r.next_page_token.is_empty() {
            return Ok(out);
        }
        out.next_page_token = r.next_page_token;
    }
}

/// A request carrying `authorization: Bearer <token>`, as every authenticated call sends it.
pub fn authed<T>(msg: T, token: &str) -> Result<tonic::Request<T>, tonic::Status> {
    let mut r = tonic::Request::new(msg);
    let v = tonic::metadata::MetadataValue::try_from(format!("Bearer {token}"))
        .map_err(|_| tonic::Status::invalid_argument("token is not a valid header value"))?;
    r.metadata_mut().insert("authorization", v);
    Ok(r)
}

/// Resolves on Ctrl-C or SIGTERM: when a worker, learner or server begins its graceful stop.
pub async fn stop_signal() {
    let term = async {
        #[cfg(unix)]
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        {
            s.recv().await;
            return;
        }
        std::future::pending::<()>().await
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {},
        _ = term => {},
    }
}

/// The encoded file descriptor set, for gRPC server reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/league_descriptor.bin"));

/// Longest failure reason a worker's report may carry (`ReportResultRequest.failure`, bytes).
pub const FAILURE_BYTES_MAX: usize = 1024;

/// Longest a client waits for a TCP and HTTP/2 connection to the coordinator (ms).
pub const CONNECT_TIMEOUT_MS: u64 = 10_000;

/// Longest a worker or learner waits for a call's response to start (ms): the coordinator's
/// own default call timeout (`limits.call_timeout_ms`), so a call the server still works on is
/// not given up first. A server stream (trajectories, checkpoint chunks) is not cut by it once
/// its response has started.
pub const CALL_TIMEOUT_MS: u64 = 60_000;

/// Interval of a client's HTTP/2 pings, also while idle (ms): a peer that stops answering (a
/// half-open connection, a dead coordinator) is noticed within this plus
/// [`KEEPALIVE_TIMEOUT_MS`] instead of never.
pub const KEEPALIVE_INTERVAL_MS: u64 = 20_000;

/// How long a ping may go unanswered before the client drops the connection (ms).
pub const KEEPALIVE_TIMEOUT_MS: u64 = 20_000;

/// The environment variable naming a PEM file of CA certificates that clients trust for
/// `https://` coordinator URLs, besides the public web roots (a league's private CA).
pub const TLS_CA_ENV: &str = "LEAGUE_TLS_CA";

/// The environment variables naming a client's certificate chain and key (PEM files), which it
/// presents to a coordinator that requires client certificates (mutual TLS).
pub const TLS_CLIENT_CERT_ENV: &str = "LEAGUE_TLS_CLIENT_CERT";
/// See [`TLS_CLIENT_CERT_ENV`].
pub const TLS_CLIENT_KEY_ENV: &str = "LEAGUE_TLS_CLIENT_KEY";

/// A client's TLS files: the CA it trusts besides the public roots, and its own certificate
/// and key for mutual TLS (both or neither). With the `clap` feature these are also the
/// clients' flags `--ca`, `--client-cert`, `--client-key`, each read from its environment
/// variable ([`TLS_CA_ENV`], [`TLS_CLIENT_CERT_ENV`], [`TLS_CLIENT_KEY_ENV`]) when not given.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct ClientTls {
    /// CA certificates (PEM) to trust for an `https://` coordinator, besides the public roots.
    #[cfg_attr(feature = "clap", arg(long, env = TLS_CA_ENV))]
    pub ca: Option<std::path::PathBuf>,
    /// Client certificate (PEM) for a coordinator that requires one (mutual TLS).
    #[cfg_attr(
        feature = "clap",
        arg(
            long = "client-cert",
            value_name = "CLIENT_CERT",
            env = TLS_CLIENT_CERT_ENV,
            requires = "key"
        )
    )]
    pub cert: Option<std::path::PathBuf>,
    /// Private key (PEM) of --client-cert.
    #[cfg_attr(
        feature = "clap",
        arg(
            long = "client-key",
            value_name = "CLIENT_KEY",
            env = TLS_CLIENT_KEY_ENV,
            requires = "cert"
        )
    )]
    pub key: Option<std::path::PathBuf>,
}

impl ClientTls {
    /// The files the environment names ([`TLS_CA_ENV`], [`TLS_CLIENT_CERT_ENV`],
    /// [`TLS_CLIENT_KEY_ENV`]).
    pub fn from_env() -> Self {
        let path = |k: &str| std::env::var_os(k).map(std::path::PathBuf::from);
        Self {
            ca: path(TLS_CA_ENV),
            cert: path(TLS_CLIENT_CERT_ENV),
            key: path(TLS_CLIENT_KEY_ENV),
        }
    }
}

/// The endpoint every client of the coordinator connects through: connect and call timeouts
/// and HTTP/2 keepalive as above, no Nagle delay; for an `https://` URL, TLS with the files the
/// environment names ([`ClientTls::from_env`]).
pub fn endpoint(url: &str) -> Result<tonic::transport::Endpoint, EndpointError> {
    endpoint_with_tls(url, &ClientTls::from_env())
}

/// [`endpoint`] with these TLS files.
pub fn endpoint_with_tls(
    url: &str,
    tls: &ClientTls,
) -> Result<tonic::transport::Endpoint, EndpointError> {
    let read = |p: &Option<std::path::PathBuf>| {
        p.as_ref()
            .map(|p| {
                std::fs::read(p).map_err(|e| EndpointError::Tls(format!("{}: {e}", p.display())))
            })
            .transpose()
    };
    let identity = match (read(&tls.cert)?, read(&tls.key)?) {
        (Some(c), Some(k)) => Some(tonic::transport::Identity::from_pem(c, k)),
        (None, None) => None,
        _ => {
            return Err(EndpointError::Tls(
                "a client certificate needs its key, and a key its certificate".into(),
            ));
        }
    };
    Ok(endpoint_with(url, read(&tls.ca)?.as_deref(), identity)?)
}

/// Why [`endpoint`] could not build an endpoint.
#[derive(Debug, thiserror::Error)]
pub enum EndpointError {
    /// The URL or the TLS settings were refused.
    #[error(transparent)]
    Transport(#[from] tonic::transport::Error),
    /// A TLS file could not be read, or a certificate came without its key.
    #[error("TLS files: {0}")]
    Tls(String),
}

/// [`endpoint`] trusting `ca_pem` (PEM CA certificates) for `https://` URLs instead of reading
/// [`TLS_CA_ENV`].
pub fn endpoint_with_ca(
    url: &str,
    ca_pem: Option<&[u8]>,
) -> Result<tonic::transport::Endpoint, tonic::transport::Error> {
    endpoint_with(url, ca_pem, None)
}

/// [`endpoint_with_ca`] presenting `identity` (a client certificate and key) when the server
/// asks for one.
pub fn endpoint_with(
    url: &str,
    ca_pem: Option<&[u8]>,
    identity: Option<tonic::transport::Identity>,
) -> Result<tonic::transport::Endpoint, tonic::transport::Error> {
    use std::time::Duration;
    let ms = Duration::from_millis;
    let mut e = tonic::transport::Endpoint::from_shared(url.to_string())?
        .connect_timeout(ms(CONNECT_TIMEOUT_MS))
        .timeout(ms(CALL_TIMEOUT_MS))
        .http2_keep_alive_interval(ms(KEEPALIVE_INTERVAL_MS))
        .keep_alive_timeout(ms(KEEPALIVE_TIMEOUT_MS))
        .keep_alive_while_idle(true)
        .tcp_nodelay(true);
    if url.starts_with("https://") {
        let mut tls = tonic::transport::ClientTlsConfig::new().with_webpki_roots();
        if let Some(pem) = ca_pem {
            tls = tls.ca_certificate(tonic::transport::Certificate::from_pem(pem));
        }
        if let Some(id) = identity {
            tls = tls.identity(id);
        }
        e = e.tls_config(tls)?;
    }
    Ok(e)
}

/// Whether `s` has the API's checkpoint-hash form: a SHA-256 in 64 lowercase hex digits.
pub fn is_sha256_hex(s: &str) -> bool {
    vocab::Sha256::is_hex(s)
}

impl From<&v1::EventsSummary> for vocab::EventsSummary {
    /// The summary a report carries, without its events hash (stored in its own column).
    fn from(ev: &v1::EventsSummary) -> Self {
        Self {
            rallies: ev.rallies,
            lets: ev.lets,
            contacts: ev.contacts.clone(),
            valid_returns: ev.valid_returns.clone(),
            falls: ev.falls.clone(),
        }
    }
}

impl v1::EventsSummary {
    /// The message of a stored summary with its events hash.
    pub fn of(ev: vocab::EventsSummary, events_sha256: String) -> Self {
        Self {
            rallies: ev.rallies,
            lets: ev.lets,
            contacts: ev.contacts,
            valid_returns: ev.valid_returns,
            events_sha256,
            falls: ev.falls,
        }
    }
}

impl From<vocab::ShotPolicy> for v1::ShotPolicy {
    fn from(s: vocab::ShotPolicy) -> Self {
        match s {
            vocab::ShotPolicy::Centre => Self::Centre,
            vocab::ShotPolicy::Placed => Self::Placed,
        }
    }
}

impl From<v1::ShotPolicy> for vocab::ShotPolicy {
    fn from(s: v1::ShotPolicy) -> Self {
        match s {
            v1::ShotPolicy::Centre => Self::Centre,
            v1::ShotPolicy::Placed => Self::Placed,
        }
    }
}

impl From<&vocab::PlayerKind> for v1::PlayerKind {
    fn from(k: &vocab::PlayerKind) -> Self {
        use v1::player_kind::Kind;
        let kind = match k {
            vocab::PlayerKind::Idle => Kind::Idle(v1::Empty {}),
            vocab::PlayerKind::Tracker => Kind::Tracker(v1::Empty {}),
            vocab::PlayerKind::Planner { shots, skill_noise } => Kind::Planner(v1::PlannerParams {
                skill_noise: *skill_noise,
                shots: v1::ShotPolicy::from(*shots) as i32,
            }),
            vocab::PlayerKind::Policy { checkpoint_sha256 } => Kind::Policy(v1::PolicyParams {
                checkpoint_sha256: checkpoint_sha256.to_string(),
            }),
        };
        Self { kind: Some(kind) }
    }
}

/// A message's kind, checked: a planner's noise finite and >= 0 and its shot policy known, a
/// policy's hash 64 lowercase hex digits.
impl TryFrom<&v1::PlayerKind> for vocab::PlayerKind {
    type Error = vocab::KindError;
    fn try_from(k: &v1::PlayerKind) -> Result<Self, vocab::KindError> {
        use v1::player_kind::Kind;
        match k.kind.as_ref() {
            Some(Kind::Idle(_)) => Ok(Self::Idle),
            Some(Kind::Tracker(_)) => Ok(Self::Tracker),
            Some(Kind::Planner(p)) => {
                let shots = v1::ShotPolicy::try_from(p.shots)
                    .map_err(|_| vocab::KindError::ShotNumber(p.shots))?;
                Self::planner(p.skill_noise, shots.into())
            }
            Some(Kind::Policy(p)) => Ok(Self::Policy {
                checkpoint_sha256: p.checkpoint_sha256.parse()?,
            }),
            None => Err(vocab::KindError::Missing),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::v1;
    use prost::Message;

    #[test]
    fn player_kinds_convert_both_ways_and_bad_messages_are_refused() {
        let sha = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
        for text in [
            "idle".to_string(),
            "tracker".into(),
            "planner:0.5+placed".into(),
            format!("policy:{sha}"),
        ] {
            let k: vocab::PlayerKind = text.parse().unwrap();
            let msg = v1::PlayerKind::from(&k);
            assert_eq!(vocab::PlayerKind::try_from(&msg).unwrap(), k);
        }
        let planner = |skill_noise: f64, shots: i32| v1::PlayerKind {
            kind: Some(v1::player_kind::Kind::Planner(v1::PlannerParams {
                skill_noise,
                shots,
            })),
        };
        assert!(vocab::PlayerKind::try_from(&planner(-1.0, 0)).is_err());
        assert!(vocab::PlayerKind::try_from(&planner(f64::NAN, 0)).is_err());
        assert!(vocab::PlayerKind::try_from(&planner(0.0, 7)).is_err());
        assert!(vocab::PlayerKind::try_from(&v1::PlayerKind { kind: None }).is_err());
        let policy = v1::PlayerKind {
            kind: Some(v1::player_kind::Kind::Policy(v1::PolicyParams {
                checkpoint_sha256: "nope".into(),
            })),
        };
        assert!(vocab::PlayerKind::try_from(&policy).is_err());
    }

    #[test]
    fn messages_round_trip() {
        let m = v1::Match {
            match_id: "m1".into(),
            sides: vec![v1::MatchSide {
                player_id: "p".into(),
                version: 3,
                kind: Some(v1::PlayerKind {
                    kind: Some(v1::player_kind::Kind::Planner(v1::PlannerParams {
                        skill_noise: 0.5,
                        shots: v1::ShotPolicy::Placed as i32,
                    })),
                }),
            }],
            seed: 42,
            score: vec![11, 7],
            ..Default::default()
        };
        let back = v1::Match::decode(m.encode_to_vec().as_slice()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn descriptor_names_the_three_services() {
        let fds = prost_types::FileDescriptorSet::decode(super::FILE_DESCRIPTOR_SET).unwrap();
        let services: Vec<&str> = fds
            .file
            .iter()
            .flat_map(|f| f.service.iter())
            .filter_map(|s| s.name.as_deref())
            .collect();
        assert_eq!(
            services,
            ["LeagueService", "WorkerService", "LearnerService"]
        );
    }
}

/// Serves per evaluation job. The league cuts an evaluation of `n` serves into
/// `ceil(n / EVAL_SERVES_PER_JOB)` jobs, job `k` seeded `seed + k`, and `league eval` cuts a
/// local evaluation the same way, so both give the same counts for the same seed.
pub const EVAL_SERVES_PER_JOB: u32 = 50;
