//! The worker's Prometheus metrics, served on `/metrics` when `--metrics ADDR` is given:
//! matches played and failed, evaluation jobs, simulated seconds, matches in play, and each
//! match's wall time. One set per process (a worker process is one worker).

use std::sync::LazyLock;

use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

/// The worker's metrics.
#[derive(Debug)]
pub struct WorkerMetrics {
    registry: Registry,
    /// Matches played to the end (results, not evaluation jobs).
    pub matches_played: Counter,
    /// Matches or jobs that failed (an error or a panic).
    pub matches_failed: Counter,
    /// Evaluation jobs played.
    pub eval_jobs: Counter,
    /// Simulated seconds of the matches played.
    pub sim_seconds: Counter<f64, std::sync::atomic::AtomicU64>,
    /// Matches and jobs in play now.
    pub in_play: Gauge,
    /// Wall time of each match or job, seconds.
    pub match_wall_seconds: Histogram,
}

impl WorkerMetrics {
    fn new() -> Self {
        let mut r = Registry::default();
        fn registered<M: prometheus_client::registry::Metric + Clone>(
            r: &mut Registry,
            name: &str,
            help: &str,
            m: M,
        ) -> M {
            r.register(name, help, m.clone());
            m
        }
        Self {
            matches_played: registered(
                &mut r,
                "worker_matches_played",
                "Matches played to the end",
                Counter::default(),
            ),
            matches_failed: registered(
                &mut r,
                "worker_matches_failed",
                "Matches or jobs that failed",
                Counter::default(),
            ),
            eval_jobs: registered(
                &mut r,
                "worker_eval_jobs",
                "Evaluation jobs played",
                Counter::default(),
            ),
            sim_seconds: registered(
                &mut r,
                "worker_sim_seconds",
                "Simulated seconds of the matches played",
                Counter::default(),
            ),
            in_play: registered(
                &mut r,
                "worker_in_play",
                "Matches and jobs in play now",
                Gauge::default(),
            ),
            // 0.25 s to about 70 min, doubling.
            match_wall_seconds: registered(
                &mut r,
                "worker_match_wall_seconds",
                "Wall time of each match or job",
                Histogram::new(exponential_buckets(0.25, 2.0, 15)),
            ),
            registry: r,
        }
    }

    /// Every metric in the OpenMetrics text format.
    pub fn encode(&self) -> String {
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = prometheus_client::encoding::text::encode(&mut out, &self.registry);
        out
    }
}

/// This process's metrics.
pub static METRICS: LazyLock<WorkerMetrics> = LazyLock::new(WorkerMetrics::new);

/// Serves `/metrics` (and `/healthz`) on `listener` until the process ends.
pub async fn serve(listener: tokio::net::TcpListener) -> std::io::Result<()> {
    use axum::routing::get;
    let app = axum::Router::new()
        .route(
            "/metrics",
            get(|| async {
                (
                    [(
                        axum::http::header::CONTENT_TYPE,
                        "application/openmetrics-text; version=1.0.0; charset=utf-8",
                    )],
                    METRICS.encode(),
                )
            }),
        )
        .route("/healthz", get(|| async { "serving\n" }));
    tracing::info!(addr = %listener.local_addr()?, "worker metrics serving");
    axum::serve(listener, app).await
}
