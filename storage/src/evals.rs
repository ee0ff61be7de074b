//! Evaluations and promotion tests.
//!
//! An evaluation's jobs are rows of `matches` ([`crate::Purpose::Evaluation`]), so they share the
//! lease, retry and idempotent-report path of matches; the evaluation's counts are the sums of
//! its finished jobs' counts and its status follows from theirs, so there is no second copy of
//! either to fall out of step. A promotion test's games are matches too
//! ([`crate::Purpose::Promotion`]), rated like any other; the test row keeps the decision.

use sqlx::Row;

use crate::{
    ConditionName, EvaluationId, EvaluationStatus, MatchStatus, NewMatch, PlayerId, PlayerVersion,
    PromotionId, PromotionStatus, Store, StoreError, insert_match_rows, sql_offset,
};

/// An evaluation to queue.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NewEvaluation {
    /// Id.
    pub evaluation_id: EvaluationId,
    /// The evaluated player version.
    pub player: PlayerVersion,
    /// The condition's name.
    pub condition: ConditionName,
    /// Serves over all jobs.
    pub serves: u32,
    /// Seed of the serve stream.
    pub seed: u64,
    /// Arena version.
    pub arena_version: String,
    /// Hash of the condition's arena config.
    pub config_hash: String,
}

/// An evaluation as stored, with its jobs' progress.
#[derive(Debug, Clone, PartialEq)]
pub struct EvaluationRow {
    /// What was asked.
    pub eval: NewEvaluation,
    /// Jobs queued.
    pub jobs: u32,
    /// Jobs done.
    pub jobs_done: u32,
    /// Jobs failed (after their lease attempts), and the first failure.
    pub jobs_failed: u32,
    /// Why a job failed.
    pub failure: Option<String>,
    /// Queued at.
    pub created_ms: i64,
    /// The last job's finish, once every job is done.
    pub finished_ms: Option<i64>,
    /// The counts each finished job reported (JSON objects, as reported).
    pub job_counts: Vec<serde_json::Value>,
}

impl EvaluationRow {
    /// Failed once a job failed, done once every job is done, else running.
    pub fn status(&self) -> EvaluationStatus {
        if self.jobs_failed > 0 {
            EvaluationStatus::Failed
        } else if self.jobs_done >= self.jobs {
            EvaluationStatus::Done
        } else {
            EvaluationStatus::Running
        }
    }
}

/// The parameters of a promotion test (fishtest's GSPRT on paired games).
#[derive(Debug, Clone, PartialEq)]
pub struct PromotionTest {
    /// Id of the test.
    pub promotion_id: PromotionId,
    /// H0: the candidate is at most `elo0` stronger.
    pub elo0: f64,
    /// H1: the candidate is at least `elo1` stronger.
    pub elo1: f64,
    /// False-H1 rate.
    pub alpha: f64,
    /// False-H0 rate.
    pub beta: f64,
    /// Pairs after which the test stops undecided.
    pub pairs_max: u32,
}

/// A promotion test as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct PromotionRow {
    /// Parameters.
    pub test: PromotionTest,
    /// The player.
    pub player_id: PlayerId,
    /// The published version under test.
    pub candidate: u32,
    /// The version the league followed when the test started.
    pub incumbent: u32,
    /// Where the test is, and how it ended.
    pub status: PromotionStatus,
    /// Pairs queued so far.
    pub pairs_queued: u32,
    /// The latest log-likelihood ratio.
    pub llr: f64,
    /// Pairs counted in it.
    pub pairs: u32,
    /// Pairs by the candidate's pair score 0, 0.5, 1, 1.5, 2.
    pub pentanomial: [u64; 5],
    /// Started at.
    pub created_ms: i64,
    /// Decided at.
    pub finished_ms: Option<i64>,
}

/// One finished game of a promotion test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PromotionGame {
    /// Its pair.
    pub pair: u32,
    /// The candidate won it.
    pub candidate_won: bool,
}

const EVALUATION_COLUMNS: &str = "SELECT e.evaluation_id AS evaluation_id, \
    e.player_id AS player_id, e.version AS version, e.condition AS condition, \
    e.serves AS serves, e.seed AS seed, e.arena_version AS arena_version, \
    e.config_hash AS config_hash, e.jobs AS jobs, e.created_ms AS created_ms, \
    (SELECT COUNT(*) FROM matches m WHERE m.evaluation_id = e.evaluation_id AND m.status = 'done') \
    AS jobs_done, \
    (SELECT COUNT(*) FROM matches m WHERE m.evaluation_id = e.evaluation_id AND m.status = 'failed') \
    AS jobs_failed, \
    (SELECT MIN(failure) FROM matches m WHERE m.evaluation_id = e.evaluation_id AND m.status = 'failed') \
    AS failure, \
    (SELECT MAX(finished_ms) FROM matches m WHERE m.evaluation_id = e.evaluation_id AND m.status = 'done') \
    AS last_finished_ms, \
    (SELECT json_group_array(json(eval_counts)) FROM matches m \
     WHERE m.evaluation_id = e.evaluation_id AND m.status = 'done') AS job_counts \
    FROM evaluations e";

/// A row of [`EVALUATION_COLUMNS`], decoded by column name.
fn evaluation_row(r: &sqlx::sqlite::SqliteRow) -> Result<EvaluationRow, StoreError> {
    let count = |c: &str| r.try_get::<u32, _>(c);
    let jobs = count("jobs")?;
    let jobs_done = count("jobs_done")?;
    let counts: String = r.try_get("job_counts")?;
    let evaluation_id: EvaluationId = r.try_get("evaluation_id")?;
    Ok(EvaluationRow {
        job_counts: crate::json_column(
            "evaluation",
            evaluation_id.as_str(),
            "job_counts",
            &counts,
        )?,
        eval: NewEvaluation {
            evaluation_id,
            player: PlayerVersion::new(r.try_get::<PlayerId, _>("player_id")?, count("version")?),
            condition: r.try_get("condition")?,
            serves: count("serves")?,
            seed: r.try_get::<i64, _>("seed")? as u64,
            arena_version: r.try_get("arena_version")?,
            config_hash: r.try_get("config_hash")?,
        },
        jobs,
        jobs_done,
        jobs_failed: count("jobs_failed")?,
        failure: r.try_get("failure")?,
        created_ms: r.try_get("created_ms")?,
        finished_ms: if jobs_done >= jobs {
            r.try_get("last_finished_ms")?
        } else {
            None
        },
    })
}

const PROMOTION_COLUMNS: &str = "SELECT promotion_id, player_id, candidate, incumbent, status, \
    elo0, elo1, alpha, beta, pairs_max, pairs_queued, llr, pairs, pentanomial, created_ms, \
    finished_ms FROM promotions";

/// A row of [`PROMOTION_COLUMNS`], decoded by column name.
fn promotion_row(r: &sqlx::sqlite::SqliteRow) -> Result<PromotionRow, StoreError> {
    let count = |c: &str| r.try_get::<u32, _>(c);
    let penta: String = r.try_get("pentanomial")?;
    let promotion_id: PromotionId = r.try_get("promotion_id")?;
    let pentanomial: [u64; 5] =
        crate::json_column("promotion", promotion_id.as_str(), "pentanomial", &penta)?;
    Ok(PromotionRow {
        test: PromotionTest {
            promotion_id,
            elo0: r.try_get("elo0")?,
            elo1: r.try_get("elo1")?,
            alpha: r.try_get("alpha")?,
            beta: r.try_get("beta")?,
            pairs_max: count("pairs_max")?,
        },
        player_id: r.try_get("player_id")?,
        candidate: count("candidate")?,
        incumbent: count("incumbent")?,
        status: r.try_get("status")?,
        pairs_queued: count("pairs_queued")?,
        llr: r.try_get("llr")?,
        pairs: count("pairs")?,
        pentanomial,
        created_ms: r.try_get("created_ms")?,
        finished_ms: r.try_get("finished_ms")?,
    })
}

/// Drops the queued (not yet leased) games of a player's tests that are no longer testing.
async fn drop_queued_games(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    player_id: &PlayerId,
) -> Result<(), StoreError> {
    sqlx::query(
        "DELETE FROM matches WHERE status = 'pending' AND promotion_id IN \
         (SELECT promotion_id FROM promotions WHERE player_id = ?1 AND status != 'testing')",
    )
    .bind(player_id)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// Starts a test of `candidate` against `incumbent`, superseding the player's running test.
pub(crate) async fn start_promotion(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    player_id: &PlayerId,
    candidate: u32,
    incumbent: u32,
    t: &PromotionTest,
    now_ms: i64,
) -> Result<(), StoreError> {
    if !(t.alpha > 0.0 && t.alpha < 0.5 && t.beta > 0.0 && t.beta < 0.5 && t.elo1 > t.elo0) {
        return Err(StoreError::InvalidArgument(format!(
            "promotion test needs 0 < alpha, beta < 0.5 and elo1 > elo0, got {t:?}"
        )));
    }
    sqlx::query(
        "UPDATE promotions SET status = 'superseded', finished_ms = ?2 \
         WHERE player_id = ?1 AND status = 'testing'",
    )
    .bind(player_id)
    .bind(now_ms)
    .execute(&mut **tx)
    .await?;
    drop_queued_games(tx, player_id).await?;
    sqlx::query(
        "INSERT INTO promotions (promotion_id, player_id, candidate, incumbent, status, elo0, \
         elo1, alpha, beta, pairs_max, created_ms) \
         VALUES (?1, ?2, ?3, ?4, 'testing', ?5, ?6, ?7, ?8, ?9, ?10)",
    )
    .bind(&t.promotion_id)
    .bind(player_id)
    .bind(i64::from(candidate))
    .bind(i64::from(incumbent))
    .bind(t.elo0)
    .bind(t.elo1)
    .bind(t.alpha)
    .bind(t.beta)
    .bind(i64::from(t.pairs_max))
    .bind(now_ms)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

impl Store {
    /// Queues an evaluation and its jobs in one transaction (all or none).
    pub async fn insert_evaluation(
        &self,
        e: &NewEvaluation,
        jobs: &[NewMatch],
        now_ms: i64,
    ) -> Result<(), StoreError> {
        if jobs.is_empty() || e.serves == 0 {
            return Err(StoreError::InvalidArgument(
                "an evaluation needs at least one serve".into(),
            ));
        }
        let mut tx = self.write_tx().await?;
        sqlx::query(
            "INSERT INTO evaluations (evaluation_id, player_id, version, condition, serves, seed, \
             arena_version, config_hash, jobs, created_ms) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
        )
        .bind(&e.evaluation_id)
        .bind(&e.player.player)
        .bind(i64::from(e.player.version))
        .bind(&e.condition)
        .bind(i64::from(e.serves))
        .bind(e.seed as i64)
        .bind(&e.arena_version)
        .bind(&e.config_hash)
        .bind(jobs.len() as i64)
        .bind(now_ms)
        .execute(&mut *tx)
        .await
        .map_err(|err| match &err {
            sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                StoreError::NotFound(format!("player version {}", e.player))
            }
            sqlx::Error::Database(d) if d.is_unique_violation() => {
                StoreError::AlreadyExists(format!("evaluation {}", e.evaluation_id))
            }
            _ => StoreError::Database(err),
        })?;
        insert_match_rows(&mut tx, jobs, now_ms).await?;
        tx.commit().await?;
        Ok(())
    }

    /// An evaluation with its jobs' progress and counts.
    pub async fn get_evaluation(
        &self,
        evaluation_id: &EvaluationId,
    ) -> Result<EvaluationRow, StoreError> {
        let r = sqlx::query(&format!("{EVALUATION_COLUMNS} WHERE e.evaluation_id = ?1"))
            .bind(evaluation_id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| StoreError::NotFound(format!("evaluation {evaluation_id}")))?;
        evaluation_row(&r)
    }

    /// Evaluations, newest first, optionally of one player and version.
    pub async fn list_evaluations(
        &self,
        player_id: Option<&PlayerId>,
        version: Option<u32>,
    ) -> Result<Vec<EvaluationRow>, StoreError> {
        self.evaluations_page(player_id, version, 0, u32::MAX).await
    }

    /// Up to `limit` of [`Store::list_evaluations`]' rows from `offset`, read by SQL.
    pub async fn evaluations_page(
        &self,
        player_id: Option<&PlayerId>,
        version: Option<u32>,
        offset: u64,
        limit: u32,
    ) -> Result<Vec<EvaluationRow>, StoreError> {
        let sql = format!(
            "{EVALUATION_COLUMNS} WHERE (?1 IS NULL OR e.player_id = ?1) \
             AND (?2 IS NULL OR e.version = ?2) ORDER BY e.created_ms DESC, e.evaluation_id \
             LIMIT ?3 OFFSET ?4"
        );
        let query = sqlx::query(&sql)
            .bind(player_id)
            .bind(version.map(i64::from))
            .bind(i64::from(limit))
            .bind(sql_offset(offset));
        self.fetch_rows(query, evaluation_row).await
    }

    /// Promotion tests, newest first, optionally of one player and in one status.
    pub async fn list_promotions(
        &self,
        player_id: Option<&PlayerId>,
        status: Option<PromotionStatus>,
    ) -> Result<Vec<PromotionRow>, StoreError> {
        self.promotions_page(player_id, status, 0, u32::MAX).await
    }

    /// Up to `limit` of [`Store::list_promotions`]' rows from `offset`, read by SQL.
    pub async fn promotions_page(
        &self,
        player_id: Option<&PlayerId>,
        status: Option<PromotionStatus>,
        offset: u64,
        limit: u32,
    ) -> Result<Vec<PromotionRow>, StoreError> {
        let sql = format!(
            "{PROMOTION_COLUMNS} WHERE (?1 IS NULL OR player_id = ?1) \
             AND (?2 IS NULL OR status = ?2) ORDER BY created_ms DESC, promotion_id \
             LIMIT ?3 OFFSET ?4"
        );
        let query = sqlx::query(&sql)
            .bind(player_id)
            .bind(status)
            .bind(i64::from(limit))
            .bind(sql_offset(offset));
        self.fetch_rows(query, promotion_row).await
    }

    /// A test's finished games, by pair, and how many of its games are queued or leased.
    pub async fn promotion_games(
        &self,
        t: &PromotionRow,
    ) -> Result<(Vec<PromotionGame>, u64), StoreError> {
        let rows = sqlx::query(
            "SELECT promotion_pair, version_a, version_b, winner, status FROM matches \
             WHERE promotion_id = ?1 ORDER BY promotion_pair, match_id",
        )
        .bind(&t.test.promotion_id)
        .fetch_all(&self.pool)
        .await?;
        let (mut games, mut in_flight) = (Vec::new(), 0);
        for r in rows {
            match r.try_get::<MatchStatus, _>("status")? {
                MatchStatus::Done => {
                    let winner: i64 = r.try_get("winner")?;
                    let won = r.try_get::<i64, _>(if winner == 0 {
                        "version_a"
                    } else {
                        "version_b"
                    })?;
                    games.push(PromotionGame {
                        pair: r.try_get::<u32, _>("promotion_pair")?,
                        candidate_won: won == i64::from(t.candidate),
                    });
                }
                MatchStatus::Pending | MatchStatus::Leased => in_flight += 1,
                MatchStatus::Failed => {}
            }
        }
        Ok((games, in_flight))
    }

    /// Queues a test's next games and records `pairs_queued`, if it is still testing (returns
    /// false, queueing nothing, otherwise).
    pub async fn queue_promotion_games(
        &self,
        promotion_id: &PromotionId,
        games: &[NewMatch],
        pairs_queued: u32,
        now_ms: i64,
    ) -> Result<bool, StoreError> {
        let mut tx = self.write_tx().await?;
        let r = sqlx::query(
            "UPDATE promotions SET pairs_queued = ?2 WHERE promotion_id = ?1 AND status = 'testing'",
        )
        .bind(promotion_id)
        .bind(i64::from(pairs_queued))
        .execute(&mut *tx)
        .await?;
        if r.rows_affected() == 0 {
            return Ok(false);
        }
        insert_match_rows(&mut tx, games, now_ms).await?;
        tx.commit().await?;
        Ok(true)
    }

    /// Records a running test's state and, with a decision (promoted, rejected, undecided),
    /// ends it: a promoted candidate becomes the player's current version (unless a newer one
    /// already is) and the test's queued games are dropped, in the same transaction. Returns
    /// false when the test was no longer running (nothing changes).
    pub async fn update_promotion(
        &self,
        t: &PromotionRow,
        llr: f64,
        pairs: u32,
        pentanomial: [u64; 5],
        decision: Option<PromotionStatus>,
        now_ms: i64,
    ) -> Result<bool, StoreError> {
        if let Some(d) = decision
            && !d.is_decision()
        {
            return Err(StoreError::InvalidArgument(format!(
                "unknown promotion decision '{d}'"
            )));
        }
        let mut tx = self.write_tx().await?;
        let r = sqlx::query(
            "UPDATE promotions SET llr = ?2, pairs = ?3, pentanomial = ?4, \
             status = COALESCE(?5, status), finished_ms = CASE WHEN ?5 IS NULL THEN NULL ELSE ?6 END \
             WHERE promotion_id = ?1 AND status = 'testing'",
        )
        .bind(&t.test.promotion_id)
        .bind(llr)
        .bind(i64::from(pairs))
        .bind(serde_json::json!(pentanomial).to_string())
        .bind(decision)
        .bind(now_ms)
        .execute(&mut *tx)
        .await?;
        if r.rows_affected() == 0 {
            return Ok(false);
        }
        if decision == Some(PromotionStatus::Promoted) {
            sqlx::query(
                "UPDATE players SET current_version = ?2 \
                 WHERE player_id = ?1 AND current_version < ?2",
            )
            .bind(&t.player_id)
            .bind(i64::from(t.candidate))
            .execute(&mut *tx)
            .await?;
        }
        if decision.is_some() {
            drop_queued_games(&mut tx, &t.player_id).await?;
        }
        tx.commit().await?;
        Ok(true)
    }
}
