//! The coordinator's start-up: every gRPC service on one port with its limits, TLS, gRPC
//! health (kept in step with whether the store can write) and server reflection, beside the
//! scheduler and the background Bradley-Terry fit.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use proto::v1::league_service_server::LeagueServiceServer;
use tokio::net::TcpListener;

use crate::core::League;
use crate::service::{ADD_PLAYER_BYTES_MAX, LeagueApi};

/// How often the store's write probe runs while it can write (ms).
pub const WRITE_PROBE_HEALTHY_MS: u64 = 1_000;
/// How often it runs while it cannot (ms): how soon health returns after space is freed.
pub const WRITE_PROBE_FAILING_MS: u64 = 250;

/// Sets the health of the server as a whole (`""`) and of each of its services.
async fn set_health(
    reporter: &tonic_health::server::HealthReporter,
    status: tonic_health::ServingStatus,
) {
    use proto::v1::learner_service_server::LearnerServiceServer;
    use proto::v1::worker_service_server::WorkerServiceServer;
    use tonic::server::NamedService;
    reporter.set_service_status("", status).await;
    for name in [
        <LeagueServiceServer<LeagueApi> as NamedService>::NAME,
        <WorkerServiceServer<crate::workers::WorkerApi> as NamedService>::NAME,
        <LearnerServiceServer<crate::learners::LearnerApi> as NamedService>::NAME,
    ] {
        reporter.set_service_status(name, status).await;
    }
}

/// Keeps gRPC health in step with whether the store can write ([`storage::Store::probe_write`]):
/// every service, and the server as a whole (`""`), is NOT_SERVING while the probe fails (a
/// full disk, an I/O error) and SERVING again from the first probe that succeeds.
async fn write_health(league: Arc<League>, reporter: tonic_health::server::HealthReporter) {
    use tonic_health::ServingStatus;
    let mut serving = true;
    loop {
        let probe = league.store.probe_write().await;
        let ok = probe.is_ok();
        match probe {
            Err(e) if serving => {
                tracing::error!(error = %e, "the store cannot write; health is NOT_SERVING until it can")
            }
            Ok(()) if !serving => tracing::info!("the store writes again; health is SERVING"),
            _ => {}
        }
        serving = ok;
        league
            .store_writable
            .store(ok, std::sync::atomic::Ordering::Relaxed);
        let status = if ok {
            ServingStatus::Serving
        } else {
            ServingStatus::NotServing
        };
        set_health(&reporter, status).await;
        let wait = if ok {
            WRITE_PROBE_HEALTHY_MS
        } else {
            WRITE_PROBE_FAILING_MS
        };
        tokio::time::sleep(Duration::from_millis(wait)).await;
    }
}

/// Serves the league on `listener` until `shutdown` resolves: LeagueService, WorkerService and
/// LearnerService with their message limits, gRPC health (SERVING while the store can write) and server
/// reflection (v1), all on one port; and, beside them, the scheduler and the background
/// Bradley-Terry fit.
pub async fn run(
    listener: TcpListener,
    league: Arc<League>,
    shutdown: impl Future<Output = ()> + Send,
) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    use proto::v1::learner_service_server::LearnerServiceServer;
    use proto::v1::worker_service_server::WorkerServiceServer;
    let limit = league.cfg.limits.message_bytes_max;
    let (reporter, health) = tonic_health::server::health_reporter();
    set_health(&reporter, tonic_health::ServingStatus::Serving).await;
    let reflection = tonic_reflection::server::Builder::configure()
        .register_encoded_file_descriptor_set(proto::FILE_DESCRIPTOR_SET)
        .register_encoded_file_descriptor_set(tonic_health::pb::FILE_DESCRIPTOR_SET)
        .build_v1()?;
    let users = LeagueServiceServer::new(LeagueApi::new(Arc::clone(&league)))
        .max_decoding_message_size(ADD_PLAYER_BYTES_MAX.max(limit))
        .max_encoding_message_size(limit);
    let workers = WorkerServiceServer::new(crate::workers::WorkerApi::new(Arc::clone(&league)))
        .max_decoding_message_size(limit)
        .max_encoding_message_size(limit);
    let learners = LearnerServiceServer::new(crate::learners::LearnerApi::new(Arc::clone(&league)))
        .max_decoding_message_size(limit)
        .max_encoding_message_size(limit);
    // Leases whose workers could not heartbeat while this coordinator was down get a full
    // term from now, so a restart expires none of them before their workers can reach it.
    let term = i64::from(league.cfg.leases.lease_duration_ms);
    match league
        .store
        .extend_leases(crate::clock::now_ms() + term)
        .await
    {
        Ok(0) => {}
        Ok(n) => tracing::info!(
            leases = n,
            term_ms = term,
            "live leases given a fresh term at start"
        ),
        Err(e) => tracing::warn!(error = %e, "could not extend the live leases at start"),
    }
    // A first fit in the background, so GetRatings serves Bradley-Terry for a league restarted
    // on its file (until it lands, GetRatings orders by Elo and bt_computed_ms is 0).
    league.results_arrived.notify_one();
    let scheduler = tokio::spawn(crate::scheduler::run(Arc::clone(&league)));
    let fitter = tokio::spawn(Arc::clone(&league).bt_loop());
    let prober = tokio::spawn(write_health(Arc::clone(&league), reporter));
    let sweeper = tokio::spawn(Arc::clone(&league.conns).sweep_loop());
    tracing::info!(
        addr = %listener.local_addr()?,
        arena_version = %league.arena.version,
        config_hash = %league.arena.config_hash,
        "league serving"
    );
    let closer = Arc::clone(&league);
    let shutdown = async move {
        shutdown.await;
        closer.close_streams();
    };
    let limits = &league.cfg.limits;
    let ms = std::time::Duration::from_millis;
    let mut builder = tonic::transport::Server::builder();
    let tls = &league.cfg.tls;
    if tls.enabled() {
        let read = |p: &std::path::Path| {
            std::fs::read(p).map_err(|e| format!("reading {}: {e}", p.display()))
        };
        let identity =
            tonic::transport::Identity::from_pem(read(&tls.cert_pem)?, read(&tls.key_pem)?);
        let mut server_tls = tonic::transport::ServerTlsConfig::new().identity(identity);
        let mutual = !tls.client_ca_pem.as_os_str().is_empty();
        if mutual {
            let ca = tonic::transport::Certificate::from_pem(read(&tls.client_ca_pem)?);
            server_tls = server_tls.client_ca_root(ca);
        }
        builder = builder.tls_config(server_tls)?;
        tracing::info!(cert = %tls.cert_pem.display(), client_certificates = mutual, "TLS on");
    }
    let served = builder
        .max_concurrent_streams(limits.connection_streams_max)
        .concurrency_limit_per_connection(limits.connection_calls_max)
        .timeout(ms(limits.call_timeout_ms))
        .http2_keepalive_interval(Some(ms(limits.keepalive_interval_ms)))
        .http2_keepalive_timeout(Some(ms(limits.keepalive_timeout_ms)))
        .layer(crate::gate::GateLayer::new(
            Arc::new(league.tokens.clone()),
            league.conns.open_bodies(),
        ))
        .add_service(health)
        .add_service(reflection)
        .add_service(users)
        .add_service(workers)
        .add_service(learners)
        .serve_with_incoming_shutdown(
            league.conns.incoming(listener, crate::conns::Port::Grpc),
            shutdown,
        )
        .await;
    scheduler.abort();
    fitter.abort();
    prober.abort();
    sweeper.abort();
    league.store.close().await;
    served?;
    Ok(())
}
