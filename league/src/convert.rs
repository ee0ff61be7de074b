//! The edge between the store's rows and the protobuf messages: typed errors to canonical
//! status codes, stored player kinds to and from their JSON, rows to messages, and pages.

use proto::v1::{self, player_kind::Kind};
use storage::{MatchRow, PlayerRow, RatingRow, StoreError};
use tonic::Status;

/// The league's own error at the edge.
pub fn status_of(e: StoreError) -> Status {
    match e {
        StoreError::NotFound(m) => Status::not_found(format!("{m} not found")),
        StoreError::AlreadyExists(m) => Status::already_exists(format!("{m} already exists")),
        StoreError::FailedPrecondition(m) => Status::failed_precondition(m),
        StoreError::InvalidArgument(m) => Status::invalid_argument(m),
        StoreError::Corrupt(m) => Status::data_loss(format!("checkpoint {m} failed verification")),
        e @ StoreError::CorruptColumn { .. } => Status::data_loss(e.to_string()),
        // Internals stay inside: the log has the details.
        StoreError::Database(e) => {
            tracing::error!(error = %e, "database error");
            Status::internal("an internal database error")
        }
        StoreError::Migrate(e) => {
            tracing::error!(error = %e, "migration error");
            Status::internal("an internal database error")
        }
        StoreError::Batch(e) => {
            tracing::error!(error = %e, "result batch failed");
            Status::unavailable("the result could not be stored; report it again")
        }
    }
}

/// The stored JSON of a player kind (the league never interprets it beyond this).
pub fn kind_to_json(kind: &v1::PlayerKind) -> Result<String, Status> {
    let v = match kind.kind.as_ref() {
        Some(Kind::Idle(_)) => serde_json::json!({"kind": "idle"}),
        Some(Kind::Tracker(_)) => serde_json::json!({"kind": "tracker"}),
        Some(Kind::Planner(p)) => {
            if !(p.skill_noise.is_finite() && p.skill_noise >= 0.0) {
                return Err(Status::invalid_argument("planner skill_noise must be >= 0"));
            }
            match v1::ShotPolicy::try_from(p.shots) {
                // The centre policy's JSON is the one stored before shot policies existed.
                Ok(v1::ShotPolicy::Centre) => {
                    serde_json::json!({"kind": "planner", "skill_noise": p.skill_noise})
                }
                Ok(v1::ShotPolicy::Placed) => serde_json::json!(
                    {"kind": "planner", "skill_noise": p.skill_noise, "shots": "placed"}
                ),
                Err(_) => return Err(Status::invalid_argument("unknown planner shot policy")),
            }
        }
        Some(Kind::Policy(p)) => {
            if !proto::is_sha256_hex(&p.checkpoint_sha256) {
                return Err(Status::invalid_argument(
                    "checkpoint_sha256 must be 64 lowercase hex digits",
                ));
            }
            serde_json::json!({"kind": "policy", "checkpoint_sha256": p.checkpoint_sha256})
        }
        None => return Err(Status::invalid_argument("player kind is required")),
    };
    Ok(v.to_string())
}

/// The player kind of stored JSON.
pub fn kind_from_json(s: &str) -> Option<v1::PlayerKind> {
    let v: serde_json::Value = serde_json::from_str(s).ok()?;
    let kind = match v.get("kind")?.as_str()? {
        "idle" => Kind::Idle(v1::Empty {}),
        "tracker" => Kind::Tracker(v1::Empty {}),
        "planner" => Kind::Planner(v1::PlannerParams {
            skill_noise: v.get("skill_noise").and_then(|x| x.as_f64()).unwrap_or(0.0),
            shots: match v.get("shots").and_then(|x| x.as_str()) {
                None | Some("centre") => v1::ShotPolicy::Centre,
                Some("placed") => v1::ShotPolicy::Placed,
                Some(_) => return None,
            } as i32,
        }),
        "policy" => Kind::Policy(v1::PolicyParams {
            checkpoint_sha256: v.get("checkpoint_sha256")?.as_str()?.to_string(),
        }),
        _ => return None,
    };
    Some(v1::PlayerKind { kind: Some(kind) })
}

/// The protobuf of a stored player.
pub fn player_msg(p: &PlayerRow) -> v1::Player {
    v1::Player {
        player_id: p.player_id.clone(),
        name: p.name.clone(),
        role: p.role.clone(),
        kind: kind_from_json(&p.kind_json),
        current_version: p.current_version,
        retired: p.retired,
        created_ms: p.created_ms,
        latest_version: p.latest_version,
    }
}

/// The protobuf of a stored match; `players` gives the sides' kinds.
pub fn match_msg(m: &MatchRow, players: &[PlayerRow]) -> v1::Match {
    let side = |(p, v): &(String, u32)| v1::MatchSide {
        player_id: p.clone(),
        version: *v,
        kind: players
            .iter()
            .find(|x| &x.player_id == p)
            .and_then(|x| kind_from_json(&x.kind_json)),
    };
    let ev: serde_json::Value = m
        .events_json
        .as_deref()
        .and_then(|j| serde_json::from_str(j).ok())
        .unwrap_or_default();
    let u32s = |k: &str| -> Vec<u32> {
        ev.get(k)
            .and_then(|x| x.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_u64())
                    .map(|x| x as u32)
                    .collect()
            })
            .unwrap_or_default()
    };
    let events = m.events_sha256.as_ref().map(|sha| v1::EventsSummary {
        rallies: ev.get("rallies").and_then(|x| x.as_u64()).unwrap_or(0) as u32,
        lets: ev.get("lets").and_then(|x| x.as_u64()).unwrap_or(0) as u32,
        contacts: u32s("contacts"),
        valid_returns: u32s("valid_returns"),
        events_sha256: sha.clone(),
    });
    v1::Match {
        match_id: m.spec.match_id.clone(),
        sides: vec![side(&m.spec.a), side(&m.spec.b)],
        seed: m.spec.seed,
        arena_version: m.spec.arena_version.clone(),
        config_hash: m.spec.config_hash.clone(),
        status: m.status.clone(),
        score: m.score.map(|s| s.to_vec()).unwrap_or_default(),
        winner: m.winner.unwrap_or(0) as u32,
        events,
        sim_duration_s: m.sim_duration_s.unwrap_or(0.0),
        worker_id: m.worker_id.clone().unwrap_or_default(),
        attempts: m.attempts,
        failure: m.failure.clone().unwrap_or_default(),
        created_ms: m.created_ms,
        finished_ms: m.finished_ms.unwrap_or(0),
        trajectory_player_ids: m.spec.trajectories.clone(),
        code_revision: m.spec.code_revision.clone(),
    }
}

/// The protobuf of a rating row with its Bradley-Terry fit (zeros until one covers it).
pub fn rating_msg(x: &RatingRow, bt: Option<(f64, f64, f64)>) -> v1::Rating {
    let (bt, lo, hi) = bt.unwrap_or((0.0, 0.0, 0.0));
    v1::Rating {
        player_id: x.player_id.clone(),
        version: x.version,
        name: x.name.clone(),
        elo: x.elo,
        bt,
        bt_lo95: lo,
        bt_hi95: hi,
        games: x.record[0],
        wins: x.record[1],
        losses: x.record[2],
        points_won: x.points[0],
        points_lost: x.points[1],
    }
}

/// ListPlayers, ListEvaluations and ListPromotions page size when the request names none, and
/// the largest page.
pub const LIST_PAGE: [u32; 2] = [500, 1000];

/// One page of `items` (in their order) from the offset in `token`, of `size` items (0: `sizes[0]`,
/// at most `sizes[1]`), with the next page's token (empty on the last page).
pub fn page_of<T>(
    items: Vec<T>,
    size: u32,
    token: &str,
    sizes: [u32; 2],
) -> Result<(Vec<T>, String), Status> {
    let size = match size {
        0 => sizes[0],
        n => n.min(sizes[1]),
    } as usize;
    let start = page_start(token)?.unwrap_or(0).max(0) as usize;
    let total = items.len();
    let page: Vec<T> = items.into_iter().skip(start).take(size).collect();
    let next = start + page.len();
    let token = if next < total {
        next.to_string()
    } else {
        String::new()
    };
    Ok((page, token))
}

/// The offset a page token holds (None for the first page); a token that is not one is
/// INVALID_ARGUMENT.
pub fn page_start(token: &str) -> Result<Option<i64>, Status> {
    if token.is_empty() {
        return Ok(None);
    }
    token
        .parse()
        .map(Some)
        .map_err(|_| Status::invalid_argument("malformed page_token"))
}
