//! Leases with group commit: LeaseMatches calls queue here, and one task takes up to
//! [`LEASE_BATCH_MAX`] of them at a time and serves them, in arrival order, in one write
//! transaction (each marks its worker seen, leases the oldest pending matches, and reads them
//! back), so thousands of workers leasing at once cost one writer acquisition and one commit per
//! batch instead of one each. A lease is answered only after its batch has committed.

use sqlx::SqlitePool;
use tokio::sync::{mpsc, oneshot};

use crate::{LeaseId, MatchRow, StoreError, WorkerId};

/// Most lease calls one transaction serves.
pub const LEASE_BATCH_MAX: usize = 256;
/// Lease calls waiting for the writer before callers wait to queue (bounded).
pub const LEASE_QUEUE_MAX: usize = 4_096;

/// One lease call.
#[derive(Debug, Clone)]
pub(crate) struct LeaseCall {
    pub worker_id: WorkerId,
    pub lease_id: LeaseId,
    pub max: u32,
    pub expires_ms: i64,
    pub seen_ms: Option<i64>,
}

type Job = (
    LeaseCall,
    oneshot::Sender<Result<Vec<MatchRow>, StoreError>>,
);

/// The queue's sending end.
#[derive(Debug, Clone)]
pub(crate) struct LeaseQueue {
    tx: mpsc::Sender<Job>,
}

impl LeaseQueue {
    /// Starts the lease task over the writer pool.
    pub(crate) fn start(writer: SqlitePool) -> Self {
        let (tx, mut rx) = mpsc::channel::<Job>(LEASE_QUEUE_MAX);
        tokio::spawn(async move {
            let mut jobs = Vec::with_capacity(LEASE_BATCH_MAX);
            while rx.recv_many(&mut jobs, LEASE_BATCH_MAX).await > 0 {
                let (calls, replies): (Vec<LeaseCall>, Vec<_>) = jobs.drain(..).unzip();
                let served = serve_batch(&writer, &calls).await;
                crate::reports::answer_batch(replies, served, "lease");
            }
        });
        Self { tx }
    }

    /// Queues a lease call and waits until its batch has committed.
    pub(crate) async fn submit(&self, call: LeaseCall) -> Result<Vec<MatchRow>, StoreError> {
        let (tx, rx) = oneshot::channel();
        let stopped = || StoreError::Batch {
            reason: "the lease writer has stopped".into(),
            full: false,
        };
        self.tx.send((call, tx)).await.map_err(|_| stopped())?;
        rx.await.map_err(|_| stopped())?
    }
}

/// Serves `calls` in one transaction: per call its leased rows, or NOT_FOUND for a worker not
/// registered (which leases nothing); `Err` when the transaction fails as a whole.
async fn serve_batch(
    writer: &SqlitePool,
    calls: &[LeaseCall],
) -> Result<Vec<Result<Vec<MatchRow>, StoreError>>, StoreError> {
    let mut tx = writer.begin_with("BEGIN IMMEDIATE").await?;
    let mut out = Vec::with_capacity(calls.len());
    for c in calls {
        let seen = sqlx::query(
            "UPDATE workers SET last_seen_ms = COALESCE(?1, last_seen_ms), gone = 0 \
             WHERE worker_id = ?2",
        )
        .bind(c.seen_ms)
        .bind(&c.worker_id)
        .execute(&mut *tx)
        .await?;
        if seen.rows_affected() == 0 {
            out.push(Err(StoreError::NotFound(format!(
                "worker {} (register first)",
                c.worker_id
            ))));
            continue;
        }
        sqlx::query(
            "UPDATE matches SET status = 'leased', lease_id = ?1, lease_worker = ?2, \
             lease_expires_ms = ?3, attempts = attempts + 1 WHERE match_id IN \
             (SELECT match_id FROM matches WHERE status = 'pending' \
              ORDER BY created_ms, match_id LIMIT ?4)",
        )
        .bind(&c.lease_id)
        .bind(&c.worker_id)
        .bind(c.expires_ms)
        .bind(i64::from(c.max))
        .execute(&mut *tx)
        .await?;
        let sql = format!(
            "{} WHERE lease_id = ?1 AND status = 'leased' ORDER BY created_ms, match_id",
            crate::MATCH_COLUMNS
        );
        let rows = sqlx::query(&sql)
            .bind(&c.lease_id)
            .fetch_all(&mut *tx)
            .await?;
        out.push(rows.iter().map(crate::match_row).collect());
    }
    tx.commit().await?;
    Ok(out)
}
