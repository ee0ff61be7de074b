//! The coordinator's Prometheus metrics (`/metrics` on the dashboard's port, see
//! [`crate::web`]): counters and histograms updated where the work happens, gauges read from
//! the store and the learner queues at each scrape. Names follow Prometheus' conventions
//! (`league_` prefix, base units, `_total` on counters); `deploy/grafana-league.json` charts
//! them.

use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

use crate::routing::LearnerState;

/// Latency buckets (s): 0.5 ms to about 16 s, doubling.
fn latency_buckets() -> impl Iterator<Item = f64> {
    exponential_buckets(0.000_5, 2.0, 16)
}

/// The metrics a coordinator keeps.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    /// Match results accepted (not duplicates, not evaluation jobs).
    pub matches_done: Counter,
    /// Matches a worker reported as failed.
    pub matches_failed: Counter,
    /// Evaluation jobs whose counts were accepted.
    pub eval_jobs_done: Counter,
    /// Time from a result's arrival to its commit (group commit included), seconds.
    pub result_commit_seconds: Histogram,
    /// Reports per group-commit transaction.
    pub commit_batch_reports: Histogram,
    /// Group-commit transactions that failed (nothing of them stored).
    pub commit_batches_failed: Counter,
    /// GetRatings latency, seconds.
    pub get_ratings_seconds: Histogram,
    /// Bradley-Terry fit time (the whole log, bootstrap included), seconds.
    pub bt_fit_seconds: Histogram,
    /// Trajectory chunks handed to a learner's queue.
    pub learner_chunks_delivered: Counter,
    /// Trajectory chunks refused because the learner's queue was full or it had gone.
    pub learner_chunks_refused: Counter,
    queue_depth: Gauge,
    leases_active: Gauge,
    leases_expired: Gauge,
    workers_alive: Gauge,
    cores_alive: Gauge,
    matches_stored_done: Gauge,
    learners_attached: Gauge,
    learner_queue_chunks: Gauge,
    promotion_tests_running: Gauge,
    connections_open: Gauge,
    connections_cap: Gauge,
    connections_refused: Gauge,
    connections_evicted: Gauge,
    connections_timed_out: Gauge,
    accept_errors: Gauge,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// Every metric registered, at zero.
    pub fn new() -> Self {
        let mut r = Registry::default();
        let counter = |r: &mut Registry, name: &str, help: &str| {
            let c = Counter::default();
            r.register(name, help, c.clone());
            c
        };
        let gauge = |r: &mut Registry, name: &str, help: &str| {
            let g = Gauge::default();
            r.register(name, help, g.clone());
            g
        };
        let histogram = |r: &mut Registry, name: &str, help: &str, buckets: Vec<f64>| {
            let h = Histogram::new(buckets);
            r.register(name, help, h.clone());
            h
        };
        let latency: Vec<f64> = latency_buckets().collect();
        Self {
            matches_done: counter(&mut r, "league_matches_done", "Match results accepted"),
            matches_failed: counter(
                &mut r,
                "league_matches_failed",
                "Matches workers reported failed",
            ),
            eval_jobs_done: counter(
                &mut r,
                "league_eval_jobs_done",
                "Evaluation jobs whose counts were accepted",
            ),
            result_commit_seconds: histogram(
                &mut r,
                "league_result_commit_seconds",
                "Time from a result's arrival to its commit",
                latency.clone(),
            ),
            commit_batch_reports: histogram(
                &mut r,
                "league_commit_batch_reports",
                "Reports per group-commit transaction",
                exponential_buckets(1.0, 2.0, 10).collect(),
            ),
            commit_batches_failed: counter(
                &mut r,
                "league_commit_batches_failed",
                "Group-commit transactions that failed",
            ),
            get_ratings_seconds: histogram(
                &mut r,
                "league_get_ratings_seconds",
                "GetRatings latency",
                latency.clone(),
            ),
            bt_fit_seconds: histogram(
                &mut r,
                "league_bt_fit_seconds",
                "Bradley-Terry fit time",
                latency,
            ),
            learner_chunks_delivered: counter(
                &mut r,
                "league_learner_chunks_delivered",
                "Trajectory chunks queued for learners",
            ),
            learner_chunks_refused: counter(
                &mut r,
                "league_learner_chunks_refused",
                "Trajectory chunks refused: queue full or learner gone",
            ),
            queue_depth: gauge(&mut r, "league_queue_depth", "Matches waiting for a lease"),
            leases_active: gauge(&mut r, "league_leases_active", "Matches leased now"),
            leases_expired: gauge(
                &mut r,
                "league_leases_expired",
                "Leases that ever expired (from the store)",
            ),
            workers_alive: gauge(&mut r, "league_workers_alive", "Workers not marked gone"),
            cores_alive: gauge(&mut r, "league_cores_alive", "Cores of the live workers"),
            matches_stored_done: gauge(
                &mut r,
                "league_matches_stored_done",
                "Matches done, ever (from the store)",
            ),
            learners_attached: gauge(&mut r, "league_learners_attached", "Learners attached"),
            learner_queue_chunks: gauge(
                &mut r,
                "league_learner_queue_chunks",
                "Trajectory chunks waiting in learner queues",
            ),
            promotion_tests_running: gauge(
                &mut r,
                "league_promotion_tests_running",
                "Promotion tests still testing",
            ),
            connections_open: gauge(
                &mut r,
                "league_connections_open",
                "Connections open now, both ports",
            ),
            connections_cap: gauge(
                &mut r,
                "league_connections_cap",
                "Most connections open at once (limits.connections_max, or below the open-file limit)",
            ),
            connections_refused: gauge(
                &mut r,
                "league_connections_refused",
                "Connections refused since start: every open one was authenticated or busy",
            ),
            connections_evicted: gauge(
                &mut r,
                "league_connections_evicted",
                "Idle unauthenticated connections closed since start to admit newer ones",
            ),
            connections_timed_out: gauge(
                &mut r,
                "league_connections_timed_out",
                "Connections closed since start for beginning no call, or idling unauthenticated",
            ),
            accept_errors: gauge(
                &mut r,
                "league_accept_errors",
                "Failed accepts since start (EMFILE and the like), each followed by a pause",
            ),
            registry: r,
        }
    }

    /// Sets the connection gauges from the connection table.
    pub fn set_connections(&self, conns: &crate::conns::Conns) {
        let i = |x: u64| i64::try_from(x).unwrap_or(i64::MAX);
        let (refused, evicted, timed_out, accept_errors) = conns.counts();
        self.connections_open.set(conns.open() as i64);
        self.connections_cap.set(conns.cap() as i64);
        self.connections_refused.set(i(refused));
        self.connections_evicted.set(i(evicted));
        self.connections_timed_out.set(i(timed_out));
        self.accept_errors.set(i(accept_errors));
    }

    /// Sets the gauges read at scrape time: the store's counts, the attached learners, and
    /// how many promotion tests are still testing.
    pub fn set_gauges(
        &self,
        st: &storage::StatusCounts,
        learners: &[LearnerState],
        testing: usize,
    ) {
        let i = |x: u64| i64::try_from(x).unwrap_or(i64::MAX);
        self.queue_depth.set(i(st.pending));
        self.leases_active.set(i(st.leased));
        self.leases_expired.set(i(st.leases_expired));
        self.workers_alive.set(i(st.workers_alive));
        self.cores_alive.set(i(st.cores_alive));
        self.matches_stored_done.set(i(st.done));
        self.learners_attached.set(learners.len() as i64);
        self.learner_queue_chunks
            .set(learners.iter().map(|l| l.queued_chunks as i64).sum());
        self.promotion_tests_running.set(testing as i64);
    }

    /// Every metric in the OpenMetrics text format (which Prometheus reads).
    pub fn encode(&self) -> String {
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = prometheus_client::encoding::text::encode(&mut out, &self.registry);
        out
    }

    /// Counts one group-commit batch (the store's observer).
    pub fn observe_batch(&self, b: storage::BatchCommitted) {
        self.commit_batch_reports.observe(b.reports as f64);
        if !b.committed {
            self.commit_batches_failed.inc();
        }
    }
}
