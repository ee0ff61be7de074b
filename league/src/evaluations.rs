//! Frozen-player evaluations on the league's workers (`Evaluate`, `GetEvaluation`,
//! `ListEvaluations`).
//!
//! An evaluation of `n` serves becomes `ceil(n / EVAL_SERVES_PER_JOB)` jobs, job `k` seeded
//! `seed + k` and holding the condition's arena config; both sides of a job are the evaluated
//! version. Jobs are match rows ([`storage::Purpose::Evaluation`]): leased, retried on expiry and
//! reported once like matches, never rated. The evaluation's counts are the sums of its finished
//! jobs' counts, with a Wilson 95 % interval on each rate.

use proto::EVAL_SERVES_PER_JOB;
use proto::v1;
use serde_json::json;
use storage::evals::{EvaluationRow, NewEvaluation};
use storage::{NewMatch, PlayerId, PlayerVersion, Purpose};
use tonic::Status;

use crate::clock::now_ms;
use crate::convert::status_of;
use crate::core::League;
use crate::stats::{Z95, wilson};

/// Most falls a job may report per serve it played (a humanoid is stood back up after each
/// fall, and a fall takes the better part of a second, so even one that falls at once
/// after every stand-up falls a few times per serve interval at most).
pub const FALLS_PER_SERVE_MAX: u64 = 4;

/// The condition used when a request names none.
pub const CONDITION_DEFAULT: &str = "original";

/// Counts as stored with a job's result.
pub fn counts_to_json(c: &v1::EvalCounts) -> String {
    json!({
        "serves": c.serves, "lets": c.lets, "contact": c.contact,
        "hit_at_0_12": c.hit_at_0_12, "hit_at_0_05": c.hit_at_0_05,
        "valid_returns": c.valid_returns, "net_cleared": c.net_cleared, "landed": c.landed,
        "landing_error_sum_m": c.landing_error_sum_m, "failures": c.failures,
        "falls": c.falls,
    })
    .to_string()
}

fn add_json(total: &mut v1::EvalCounts, j: &serde_json::Value) {
    let u = |k: &str| j.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
    total.serves += u("serves");
    total.lets += u("lets");
    total.contact += u("contact");
    total.hit_at_0_12 += u("hit_at_0_12");
    total.hit_at_0_05 += u("hit_at_0_05");
    total.valid_returns += u("valid_returns");
    total.net_cleared += u("net_cleared");
    total.landed += u("landed");
    total.falls += u("falls");
    total.landing_error_sum_m += j
        .get("landing_error_sum_m")
        .and_then(|v| v.as_f64())
        .unwrap_or(0.0);
    if let Some(f) = j.get("failures").and_then(|v| v.as_object()) {
        for (k, v) in f {
            *total.failures.entry(k.clone()).or_default() += v.as_u64().unwrap_or(0);
        }
    }
}

/// Checks a job's reported counts: finite, consistent, and for the serves it was given.
pub fn check_counts(c: &v1::EvalCounts, serves: u32) -> Result<(), Status> {
    let n = c.serves;
    let within = [
        c.contact,
        c.hit_at_0_12,
        c.valid_returns,
        c.net_cleared,
        c.landed,
    ]
    .iter()
    .all(|&k| k <= n)
        && c.hit_at_0_05 <= c.hit_at_0_12
        && c.failures.values().sum::<u64>() <= n
        && c.falls <= FALLS_PER_SERVE_MAX * (n + c.lets);
    if c.serves + c.lets != u64::from(serves) {
        return Err(Status::invalid_argument(format!(
            "the job had {serves} serves, the counts hold {} serves and {} lets",
            c.serves, c.lets
        )));
    }
    let error_ok = c.landing_error_sum_m.is_finite() && c.landing_error_sum_m >= 0.0;
    if !(within && error_ok) {
        return Err(Status::invalid_argument(
            "evaluation counts are inconsistent (a count above its serves, or a bad landing error)",
        ));
    }
    Ok(())
}

/// The protobuf of a stored evaluation: counts summed over its finished jobs, rates with
/// Wilson 95 % intervals.
pub fn evaluation_msg(row: &EvaluationRow) -> v1::Evaluation {
    let mut c = v1::EvalCounts::default();
    for j in &row.job_counts {
        add_json(&mut c, j);
    }
    let n = c.serves;
    let rates = [
        ("contact", c.contact),
        ("hit_at_0_12", c.hit_at_0_12),
        ("hit_at_0_05", c.hit_at_0_05),
        ("net_clearance", c.net_cleared),
        ("landing", c.landed),
        ("valid_return", c.valid_returns),
    ]
    .into_iter()
    .map(|(metric, k)| {
        let [lo95, hi95] = wilson(k, n, Z95);
        v1::EvalRate {
            metric: metric.into(),
            rate: if n == 0 { 0.0 } else { k as f64 / n as f64 },
            lo95,
            hi95,
        }
    })
    .collect();
    let e = &row.eval;
    v1::Evaluation {
        evaluation_id: e.evaluation_id.to_string(),
        player_id: e.player.player.to_string(),
        version: e.player.version,
        condition: e.condition.to_string(),
        serves: e.serves,
        seed: e.seed,
        arena_version: e.arena_version.clone(),
        config_hash: e.config_hash.clone(),
        status: row.status().to_string(),
        jobs_total: row.jobs,
        jobs_done: row.jobs_done,
        landing_error_m: if c.landed > 0 {
            c.landing_error_sum_m / c.landed as f64
        } else {
            0.0
        },
        counts: Some(c),
        rates,
        created_ms: row.created_ms,
        finished_ms: row.finished_ms.unwrap_or(0),
        failure: row.failure.clone().unwrap_or_default(),
    }
}

/// Queues an evaluation; returns it as stored (running, no jobs done).
pub async fn start(league: &League, r: v1::EvaluateRequest) -> Result<v1::Evaluation, Status> {
    let ecfg = &league.cfg.evaluation;
    let condition = if r.condition.is_empty() {
        CONDITION_DEFAULT.to_string()
    } else {
        r.condition
    };
    let Some((condition, arena)) = league.conditions.get_key_value(condition.as_str()) else {
        let known: Vec<&str> = league
            .conditions
            .keys()
            .map(storage::ConditionName::as_str)
            .collect();
        return Err(Status::invalid_argument(format!(
            "unknown condition '{condition}' (this league offers: {})",
            if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            }
        )));
    };
    let serves = if r.serves == 0 {
        ecfg.serves_default
    } else {
        r.serves
    };
    if serves > ecfg.serves_max {
        return Err(Status::invalid_argument(format!(
            "at most {} serves per evaluation",
            ecfg.serves_max
        )));
    }
    let seed = if r.seed == 0 {
        ecfg.seed_default
    } else {
        r.seed
    };
    let store = &league.store;
    let player = store
        .players_by_id(&[&PlayerId::from(&r.player_id)])
        .await
        .map_err(status_of)?
        .into_iter()
        .next()
        .ok_or_else(|| Status::not_found(format!("player '{}'", r.player_id)))?;
    let version = if r.version == 0 {
        player.current_version
    } else {
        r.version
    };
    if version > player.latest_version {
        return Err(Status::not_found(format!(
            "{} has no version {version}",
            player.player_id
        )));
    }
    let id = storage::EvaluationId::new(league.fresh_id("e", player.player_id.as_str()));
    let jobs: Vec<NewMatch> = (0..serves.div_ceil(EVAL_SERVES_PER_JOB))
        .map(|k| {
            let side = PlayerVersion::new(player.player_id.clone(), version);
            NewMatch {
                match_id: format!("{id}-{k:05}").into(),
                a: side.clone(),
                b: side,
                seed: seed.wrapping_add(u64::from(k)),
                arena_version: arena.version.clone(),
                config_hash: arena.config_hash.clone(),
                config_toml: arena.config_toml.clone(),
                code_revision: league.code_revision.clone(),
                trajectories: vec![],
                purpose: Purpose::Evaluation {
                    evaluation_id: id.clone(),
                    serves: EVAL_SERVES_PER_JOB.min(serves - k * EVAL_SERVES_PER_JOB),
                },
            }
        })
        .collect();
    let e = NewEvaluation {
        evaluation_id: id.clone(),
        player: PlayerVersion::new(player.player_id.clone(), version),
        condition: condition.clone(),
        serves,
        seed,
        arena_version: arena.version.clone(),
        config_hash: arena.config_hash.clone(),
    };
    store
        .insert_evaluation(&e, &jobs, now_ms())
        .await
        .map_err(status_of)?;
    tracing::info!(evaluation_id = %id, player_id = %player.player_id, version, %condition, serves, jobs = jobs.len(), "evaluation queued");
    let row = store.get_evaluation(&id).await.map_err(status_of)?;
    Ok(evaluation_msg(&row))
}
