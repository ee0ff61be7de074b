//! Results with group commit. Reports queue to one task that takes up to
//! [`REPORT_BATCH_MAX`] of them at a time and stores them in one write transaction of a few
//! statements (the rows travel as JSON arrays), then answers each caller after the commit. A
//! result is therefore acknowledged only once it is durable, and a busy league pays one commit
//! per batch instead of one per result.
//!
//! Within a batch, reports are judged in arrival order exactly as if they came one by one: the
//! first report of a leased match with its lease is accepted, the same match and lease again is
//! a duplicate, anything else is refused; Elo updates apply in order, so a player in two
//! results of one batch sees both.

use std::collections::HashMap;

use serde::Serialize;
use serde_json::json;
use sqlx::Row;
use sqlx::sqlite::SqlitePool;
use tokio::sync::{mpsc, oneshot};

use crate::{
    LeaseId, MatchId, MatchResult, MatchStatus, PlayerId, ReportOutcome, Sha256, StoreError,
};

/// Most results stored in one transaction.
pub const REPORT_BATCH_MAX: usize = 512;
/// Reports waiting for the writer before submitters wait for room.
pub const REPORT_QUEUE_MAX: usize = 4_096;

/// The rating update of one result: current ratings of A and B, which sides are anchors, and
/// the winner, to new ratings.
pub type RateFn = Box<dyn FnOnce([f64; 2], [bool; 2], u8) -> [f64; 2] + Send>;

/// One result to store.
pub struct Report {
    /// The match.
    pub match_id: MatchId,
    /// The lease it was played under.
    pub lease_id: LeaseId,
    /// The result.
    pub result: MatchResult,
    /// Report time.
    pub now_ms: i64,
    /// Rating of a first game, and the update (none: the result changes no rating).
    pub rating: Option<(f64, RateFn)>,
}

impl std::fmt::Debug for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Report")
            .field("match_id", &self.match_id)
            .field("lease_id", &self.lease_id)
            .finish_non_exhaustive()
    }
}

type Job = (Report, oneshot::Sender<Result<ReportOutcome, StoreError>>);

/// What the result writer tells its observer after each batch (for metrics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchCommitted {
    /// Reports in the batch.
    pub reports: usize,
    /// Time from the batch's start to its commit (or failure).
    pub elapsed: std::time::Duration,
    /// Whether the transaction committed.
    pub committed: bool,
}

/// Called by the result writer after each batch; set once with
/// [`crate::Store::observe_batches`].
pub type BatchObserver = Box<dyn Fn(BatchCommitted) + Send + Sync>;

/// Where the writer finds its observer (unset: nobody observes).
#[derive(Clone, Default)]
pub(crate) struct ObserverSlot(std::sync::Arc<std::sync::OnceLock<BatchObserver>>);

impl ObserverSlot {
    pub(crate) fn get(&self) -> Option<&BatchObserver> {
        self.0.get()
    }
    pub(crate) fn set(&self, observe: BatchObserver) -> bool {
        self.0.set(observe).is_ok()
    }
}

impl std::fmt::Debug for ObserverSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.get().is_some() {
            "observed"
        } else {
            "unobserved"
        })
    }
}

/// The queue's sending end.
#[derive(Debug, Clone)]
pub(crate) struct ReportQueue {
    tx: mpsc::Sender<Job>,
}

impl ReportQueue {
    /// Starts the writer task over the writer pool.
    pub(crate) fn start(writer: SqlitePool, observer: ObserverSlot) -> Self {
        let (tx, mut rx) = mpsc::channel::<Job>(REPORT_QUEUE_MAX);
        tokio::spawn(async move {
            let mut jobs = Vec::with_capacity(REPORT_BATCH_MAX);
            while rx.recv_many(&mut jobs, REPORT_BATCH_MAX).await > 0 {
                let (reports, replies): (Vec<Report>, Vec<_>) = jobs.drain(..).unzip();
                let (n, started) = (reports.len(), std::time::Instant::now());
                let stored = store_batch(&writer, reports).await;
                if let Some(observe) = observer.get() {
                    observe(BatchCommitted {
                        reports: n,
                        elapsed: started.elapsed(),
                        committed: stored.is_ok(),
                    });
                }
                answer_batch(replies, stored, "result");
            }
        });
        Self { tx }
    }

    /// Queues a report and waits until its batch has committed.
    pub(crate) async fn submit(&self, r: Report) -> Result<ReportOutcome, StoreError> {
        let (tx, rx) = oneshot::channel();
        let stopped = || StoreError::Batch {
            reason: "the result writer has stopped".into(),
            full: false,
        };
        self.tx.send((r, tx)).await.map_err(|_| stopped())?;
        rx.await.map_err(|_| stopped())?
    }
}

/// Sends each caller of a group-committed batch its own outcome, or, when the batch's
/// transaction failed as a whole, that failure (logged once, naming `what` the batch held).
pub(crate) fn answer_batch<T>(
    replies: Vec<oneshot::Sender<Result<T, StoreError>>>,
    outcome: Result<Vec<Result<T, StoreError>>, StoreError>,
    what: &str,
) {
    match outcome {
        Ok(outcomes) => {
            for (reply, o) in replies.into_iter().zip(outcomes) {
                let _ = reply.send(o);
            }
        }
        Err(e) => {
            let (reason, full) = (e.to_string(), e.is_full());
            tracing::error!(error = %reason, "a {what} batch failed; nothing of it was stored");
            for reply in replies {
                let _ = reply.send(Err(StoreError::Batch {
                    reason: reason.clone(),
                    full,
                }));
            }
        }
    }
}

/// A match as a batch judges it: what the store holds, updated as the batch accepts reports.
#[derive(Debug, Clone, PartialEq)]
struct MatchState {
    status: MatchStatus,
    lease: Option<LeaseId>,
    result_lease: Option<LeaseId>,
    sides: [(PlayerId, i64); 2],
    anchors: [bool; 2],
    /// An evaluation job: reports counts, changes no rating.
    evaluation: bool,
}

/// What a batch adds to one player version's rating row.
#[derive(Debug, Default, Clone, PartialEq)]
struct RatingDelta {
    elo: f64,
    games: i64,
    wins: i64,
    points_won: i64,
    points_lost: i64,
}

/// One report judged against its match (updated when accepted), as if it came alone: a result
/// that contradicts itself or its match's kind is INVALID_ARGUMENT; the first report of a
/// leased match under its lease is accepted (or of a match whose lease expired under it and
/// that is not leased again yet), the same match and lease again is a duplicate, anything else
/// is FAILED_PRECONDITION.
fn judge(m: &mut MatchState, rep: &Report) -> Result<ReportOutcome, StoreError> {
    let r = &rep.result;
    let w = usize::from(r.winner);
    let refusal = match (m.evaluation, &r.eval_counts_json) {
        (true, None) => Some("an evaluation job reports its counts".to_string()),
        (false, Some(_)) => Some(format!("match {} is not an evaluation job", rep.match_id)),
        (false, None) if r.winner > 1 || r.score[w] <= r.score[1 - w] => Some(format!(
            "winner {} does not match score {:?}",
            r.winner, r.score
        )),
        _ => None,
    };
    if let Some(why) = refusal {
        return Err(StoreError::InvalidArgument(why));
    }
    match m.status {
        MatchStatus::Done if m.result_lease.as_ref() == Some(&rep.lease_id) => {
            Ok(ReportOutcome::Duplicate)
        }
        // A late result: its lease expired, and the match waits in the queue, not yet leased
        // again (the first lease after it replaces the id).
        MatchStatus::Leased | MatchStatus::Pending if m.lease.as_ref() == Some(&rep.lease_id) => {
            m.status = MatchStatus::Done;
            m.result_lease = Some(rep.lease_id.clone());
            Ok(ReportOutcome::Accepted)
        }
        _ => Err(StoreError::FailedPrecondition(format!(
            "lease {} does not hold match {} (status {})",
            rep.lease_id, rep.match_id, m.status
        ))),
    }
}

/// Every report of a batch judged in arrival order; the accepted ones, in order.
fn judge_all(
    state: &mut HashMap<MatchId, MatchState>,
    reports: Vec<Report>,
) -> (Vec<Result<ReportOutcome, StoreError>>, Vec<Report>) {
    let mut outcomes = Vec::with_capacity(reports.len());
    let mut accepted = Vec::new();
    for rep in reports {
        let outcome = match state.get_mut(&rep.match_id) {
            None => Err(StoreError::NotFound(format!("match {}", rep.match_id))),
            Some(m) => judge(m, &rep),
        };
        if matches!(outcome, Ok(ReportOutcome::Accepted)) {
            accepted.push(rep);
        }
        outcomes.push(outcome);
    }
    (outcomes, accepted)
}

/// A finished match's row of a batch's UPDATE, keyed by its `matches` columns (the batch
/// crosses into SQL as a JSON array of these, read with `value ->> 'column'`); a field a
/// match does not set is null.
#[derive(Debug, Serialize)]
struct FinishedRow {
    match_id: MatchId,
    score_a: Option<u32>,
    score_b: Option<u32>,
    winner: Option<u8>,
    events_json: String,
    events_sha256: Option<Sha256>,
    sim_duration_s: f64,
    result_lease_id: LeaseId,
    finished_ms: i64,
    eval_counts: Option<String>,
}

/// A player version's rating change in a batch, keyed by its `ratings` columns.
#[derive(Debug, Serialize)]
struct RatingDeltaRow<'a> {
    player_id: &'a PlayerId,
    version: i64,
    elo: f64,
    games: i64,
    wins: i64,
    points_won: i64,
    points_lost: i64,
}

/// A rating-history row, keyed by its `rating_history` columns.
#[derive(Debug, Serialize)]
struct HistoryRow {
    player_id: PlayerId,
    version: i64,
    match_id: MatchId,
    elo: f64,
    time_ms: i64,
}

/// A player version, as a JSON key to join on.
#[derive(Debug, Serialize)]
struct VersionKey {
    player_id: PlayerId,
    version: i64,
}

/// The JSON array a batch statement reads with `json_each`.
pub(crate) fn json_rows<T: Serialize>(rows: &[T]) -> String {
    serde_json::to_string(rows).expect("rows of strings and numbers serialise")
}

/// What a batch's accepted reports write.
#[derive(Debug, Default)]
struct Rated {
    /// A row per finished match.
    finished: Vec<FinishedRow>,
    /// The rating deltas by player version.
    ratings: HashMap<(PlayerId, i64), RatingDelta>,
    /// One rating-history row per side rated, in order.
    history: Vec<HistoryRow>,
}

/// What the accepted reports write ([`Rated`]). Elo updates apply in order from `known` (the
/// stored ratings), so a version in two results sees both.
fn rate_accepted(
    state: &HashMap<MatchId, MatchState>,
    accepted: Vec<Report>,
    known: &HashMap<(PlayerId, i64), f64>,
) -> Rated {
    let mut ratings: HashMap<(PlayerId, i64), RatingDelta> = HashMap::new();
    let mut finished = Vec::with_capacity(accepted.len());
    let mut history = Vec::new();
    for rep in accepted {
        let m = &state[&rep.match_id];
        let r = &rep.result;
        // An evaluation's job has serve counts instead of a score.
        let scored = !m.evaluation;
        finished.push(FinishedRow {
            match_id: rep.match_id.clone(),
            score_a: scored.then_some(r.score[0]),
            score_b: scored.then_some(r.score[1]),
            winner: scored.then_some(r.winner),
            events_json: r.events.to_json(),
            events_sha256: r.events_sha256.clone(),
            sim_duration_s: r.sim_duration_s,
            result_lease_id: rep.lease_id.clone(),
            finished_ms: rep.now_ms,
            eval_counts: if scored {
                None
            } else {
                r.eval_counts_json.clone()
            },
        });
        if !scored {
            continue;
        }
        let Some((initial, rate)) = rep.rating else {
            continue;
        };
        if m.sides[0] == m.sides[1] {
            // A version against itself: nothing to learn about its rating.
            continue;
        }
        let cur = [0, 1].map(|k| {
            ratings
                .get(&m.sides[k])
                .filter(|d| d.games > 0)
                .map(|d| d.elo)
                .or_else(|| known.get(&m.sides[k]).copied())
                .unwrap_or(initial)
        });
        let new = rate(cur, m.anchors, r.winner);
        for (k, elo) in new.into_iter().enumerate() {
            let d = ratings.entry(m.sides[k].clone()).or_default();
            d.elo = elo;
            d.games += 1;
            d.wins += i64::from(usize::from(r.winner) == k);
            d.points_won += i64::from(r.score[k]);
            d.points_lost += i64::from(r.score[1 - k]);
            history.push(HistoryRow {
                player_id: m.sides[k].0.clone(),
                version: m.sides[k].1,
                match_id: rep.match_id.clone(),
                elo,
                time_ms: rep.now_ms,
            });
        }
    }
    Rated {
        finished,
        ratings,
        history,
    }
}

type Tx<'a> = sqlx::Transaction<'a, sqlx::Sqlite>;

/// The stored state of matches `ids`.
async fn load_states(
    tx: &mut Tx<'_>,
    ids: Vec<MatchId>,
) -> Result<HashMap<MatchId, MatchState>, StoreError> {
    let rows = sqlx::query(
        "SELECT m.match_id AS match_id, m.status AS status, m.lease_id AS lease_id, \
         m.result_lease_id AS result_lease_id, m.player_a AS player_a, m.version_a AS version_a, \
         m.player_b AS player_b, m.version_b AS version_b, pa.role = 'anchor' AS anchor_a, \
         pb.role = 'anchor' AS anchor_b, m.evaluation_id IS NOT NULL AS evaluation FROM matches m \
         JOIN players pa ON pa.player_id = m.player_a \
         JOIN players pb ON pb.player_id = m.player_b \
         WHERE m.match_id IN (SELECT value FROM json_each(?1))",
    )
    .bind(json!(ids).to_string())
    .fetch_all(&mut **tx)
    .await?;
    let mut state = HashMap::with_capacity(rows.len());
    for r in rows {
        state.insert(
            r.try_get("match_id")?,
            MatchState {
                status: r.try_get("status")?,
                lease: r.try_get("lease_id")?,
                result_lease: r.try_get("result_lease_id")?,
                sides: [
                    (r.try_get("player_a")?, r.try_get("version_a")?),
                    (r.try_get("player_b")?, r.try_get("version_b")?),
                ],
                anchors: [r.try_get("anchor_a")?, r.try_get("anchor_b")?],
                evaluation: r.try_get("evaluation")?,
            },
        );
    }
    Ok(state)
}

/// The player versions the accepted, rated reports involve.
fn rated_versions(
    state: &HashMap<MatchId, MatchState>,
    accepted: &[Report],
) -> Vec<(PlayerId, i64)> {
    accepted
        .iter()
        .filter(|r| r.rating.is_some())
        .flat_map(|r| state[&r.match_id].sides.clone())
        .collect()
}

/// The stored Elo of player versions `keys`.
async fn load_ratings(
    tx: &mut Tx<'_>,
    keys: Vec<(PlayerId, i64)>,
) -> Result<HashMap<(PlayerId, i64), f64>, StoreError> {
    let keys: Vec<VersionKey> = keys
        .into_iter()
        .map(|(player_id, version)| VersionKey { player_id, version })
        .collect();
    let mut known = HashMap::new();
    if keys.is_empty() {
        return Ok(known);
    }
    let rows = sqlx::query(
        "SELECT r.player_id AS player_id, r.version AS version, r.elo AS elo \
         FROM ratings r JOIN json_each(?1) j \
         ON r.player_id = j.value ->> 'player_id' AND r.version = j.value ->> 'version'",
    )
    .bind(json_rows(&keys))
    .fetch_all(&mut **tx)
    .await?;
    for r in rows {
        known.insert(
            (r.try_get("player_id")?, r.try_get("version")?),
            r.try_get("elo")?,
        );
    }
    Ok(known)
}

/// Writes the finished matches, the rating deltas and the rating history.
async fn write_accepted(tx: &mut Tx<'_>, rated: Rated) -> Result<(), StoreError> {
    let Rated {
        finished,
        ratings,
        history,
    } = rated;
    sqlx::query(
        "UPDATE matches SET status = 'done', score_a = j.value ->> 'score_a', \
         score_b = j.value ->> 'score_b', winner = j.value ->> 'winner', \
         events_json = j.value ->> 'events_json', events_sha256 = j.value ->> 'events_sha256', \
         sim_duration_s = j.value ->> 'sim_duration_s', \
         result_lease_id = j.value ->> 'result_lease_id', \
         finished_ms = j.value ->> 'finished_ms', eval_counts = j.value ->> 'eval_counts' \
         FROM json_each(?1) AS j WHERE matches.match_id = j.value ->> 'match_id'",
    )
    .bind(json_rows(&finished))
    .execute(&mut **tx)
    .await?;
    if ratings.is_empty() {
        return Ok(());
    }
    let rows: Vec<RatingDeltaRow> = ratings
        .iter()
        .map(|((p, v), d)| RatingDeltaRow {
            player_id: p,
            version: *v,
            elo: d.elo,
            games: d.games,
            wins: d.wins,
            points_won: d.points_won,
            points_lost: d.points_lost,
        })
        .collect();
    sqlx::query(
        "INSERT INTO ratings (player_id, version, elo, games, wins, losses, points_won, \
         points_lost) SELECT value ->> 'player_id', value ->> 'version', value ->> 'elo', \
         value ->> 'games', value ->> 'wins', (value ->> 'games') - (value ->> 'wins'), \
         value ->> 'points_won', value ->> 'points_lost' \
         FROM json_each(?1) WHERE true \
         ON CONFLICT (player_id, version) DO UPDATE SET elo = excluded.elo, \
         games = games + excluded.games, wins = wins + excluded.wins, \
         losses = losses + excluded.losses, points_won = points_won + excluded.points_won, \
         points_lost = points_lost + excluded.points_lost",
    )
    .bind(json_rows(&rows))
    .execute(&mut **tx)
    .await?;
    sqlx::query(
        "INSERT INTO rating_history (player_id, version, match_id, elo, time_ms) \
         SELECT value ->> 'player_id', value ->> 'version', value ->> 'match_id', \
         value ->> 'elo', value ->> 'time_ms' FROM json_each(?1) ORDER BY key",
    )
    .bind(json_rows(&history))
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// Stores a batch in one write transaction: the matches' state read, every report judged in
/// order ([`judge_all`]), the accepted ones rated ([`rate_accepted`]) and written.
async fn store_batch(
    writer: &SqlitePool,
    reports: Vec<Report>,
) -> Result<Vec<Result<ReportOutcome, StoreError>>, StoreError> {
    let mut tx = writer.begin_with("BEGIN IMMEDIATE").await?;
    let ids = reports.iter().map(|r| r.match_id.clone()).collect();
    let mut state = load_states(&mut tx, ids).await?;
    let (outcomes, accepted) = judge_all(&mut state, reports);
    if !accepted.is_empty() {
        let keys = rated_versions(&state, &accepted);
        let known = load_ratings(&mut tx, keys).await?;
        write_accepted(&mut tx, rate_accepted(&state, accepted, &known)).await?;
    }
    tx.commit().await?;
    Ok(outcomes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(status: &str, lease: Option<&str>, evaluation: bool) -> MatchState {
        MatchState {
            status: status.parse().unwrap(),
            lease: lease.map(Into::into),
            result_lease: None,
            sides: [("a".into(), 1), ("b".into(), 1)],
            anchors: [false, false],
            evaluation,
        }
    }

    fn report(match_id: &str, lease: &str, score: [u32; 2], winner: u8) -> Report {
        Report {
            match_id: match_id.into(),
            lease_id: lease.into(),
            result: MatchResult {
                score,
                winner,
                events: Default::default(),
                events_sha256: Some("e".repeat(64).parse().unwrap()),
                sim_duration_s: 1.0,
                eval_counts_json: None,
            },
            now_ms: 5,
            rating: None,
        }
    }

    #[test]
    fn reports_are_judged_in_order_as_if_they_came_alone() {
        let mut s = HashMap::from([
            ("m1".into(), state("leased", Some("l1"), false)),
            ("m2".into(), state("pending", None, false)),
            ("e1".into(), state("leased", Some("l9"), true)),
        ]);
        let (outcomes, accepted) = judge_all(
            &mut s,
            vec![
                report("m1", "l2", [11, 3], 0), // another lease
                report("m1", "l1", [3, 11], 0), // winner against the score
                report("m1", "l1", [11, 3], 0), // accepted
                report("m1", "l1", [11, 3], 0), // the same again: a duplicate
                report("m2", "l1", [11, 3], 0), // not leased
                report("zz", "l1", [11, 3], 0), // unknown
                report("e1", "l9", [0, 0], 0),  // an evaluation job without counts
            ],
        );
        let kinds: Vec<String> = outcomes
            .iter()
            .map(|o| match o {
                Ok(ReportOutcome::Accepted) => "accepted".into(),
                Ok(ReportOutcome::Duplicate) => "duplicate".into(),
                Err(StoreError::FailedPrecondition(_)) => "precondition".into(),
                Err(StoreError::InvalidArgument(_)) => "invalid".into(),
                Err(StoreError::NotFound(_)) => "not found".into(),
                Err(e) => format!("{e}"),
            })
            .collect();
        assert_eq!(
            kinds,
            [
                "precondition",
                "invalid",
                "accepted",
                "duplicate",
                "precondition",
                "not found",
                "invalid"
            ]
        );
        assert_eq!(accepted.len(), 1);
        assert_eq!(s["m1"].status, MatchStatus::Done);
        assert_eq!(s["m1"].result_lease, Some("l1".into()));
        assert_eq!(s["m2"], state("pending", None, false));
    }

    #[test]
    fn a_version_in_two_results_of_a_batch_is_rated_from_the_first() {
        let s = HashMap::from([
            ("m1".into(), state("done", Some("l1"), false)),
            ("m2".into(), state("done", Some("l2"), false)),
        ]);
        // A toy update: the winner takes 10 from the loser.
        let rated = |id: &str, lease: &str, winner: u8| Report {
            rating: Some((
                1000.0,
                Box::new(|cur: [f64; 2], _: [bool; 2], w: u8| {
                    let w = usize::from(w);
                    let mut n = cur;
                    n[w] += 10.0;
                    n[1 - w] -= 10.0;
                    n
                }) as RateFn,
            )),
            ..report(
                id,
                lease,
                if winner == 0 { [11, 4] } else { [4, 11] },
                winner,
            )
        };
        let known = HashMap::from([(("a".into(), 1), 1200.0)]);
        let Rated {
            finished,
            ratings,
            history,
        } = rate_accepted(&s, vec![rated("m1", "l1", 0), rated("m2", "l2", 0)], &known);
        assert_eq!(finished.len(), 2);
        // a starts from its stored 1200, b from the initial 1000; the second result sees the
        // first's.
        let a = &ratings[&("a".into(), 1)];
        let b = &ratings[&("b".into(), 1)];
        assert_eq!((a.elo, a.games, a.wins, a.points_won), (1220.0, 2, 2, 22));
        assert_eq!((b.elo, b.games, b.wins, b.points_lost), (980.0, 2, 0, 22));
        assert_eq!(history.len(), 4);
        assert_eq!(history[2].elo, 1220.0);
    }
}
