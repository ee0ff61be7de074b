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
        // Out of space: a condition clients wait out (RESOURCE_EXHAUSTED is gRPC's code for
        // "the entire file system is out of space").
        e if e.is_full() => {
            tracing::error!(error = %e, "the database is full");
            Status::resource_exhausted("the league's database is full (disk or quota); retry later")
        }
        // Internals stay inside: the log has the details.
        StoreError::Database(e) => {
            tracing::error!(error = %e, "database error");
            Status::internal("an internal database error")
        }
        StoreError::Migrate(e) => {
            tracing::error!(error = %e, "migration error");
            Status::internal("an internal database error")
        }
        StoreError::Batch { reason: e, .. } => {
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
        role: p.role.to_string(),
        kind: player_kind(p),
        current_version: p.current_version,
        retired: p.retired,
        created_ms: p.created_ms,
        latest_version: p.latest_version,
    }
}

/// A match's events summary as the store keeps it (`matches.events_json`): written from a
/// worker's report and read back by the same struct, so a damaged column is an error, not
/// zeros.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct StoredEvents {
    /// Rallies played.
    pub rallies: u32,
    /// Lets.
    pub lets: u32,
    /// Paddle contacts per side.
    pub contacts: Vec<u32>,
    /// Valid returns per side.
    pub valid_returns: Vec<u32>,
}

impl StoredEvents {
    /// The stored form of a report's summary.
    pub fn of(ev: &v1::EventsSummary) -> Self {
        Self {
            rallies: ev.rallies,
            lets: ev.lets,
            contacts: ev.contacts.clone(),
            valid_returns: ev.valid_returns.clone(),
        }
    }

    /// Its JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a struct of integers serialises")
    }
}

/// The sides of a stored match; `players` gives their kinds (None for a kind this league does
/// not know, which is logged).
pub fn sides_msg(m: &MatchRow, players: &[PlayerRow]) -> Vec<v1::MatchSide> {
    let side = |(p, v): &(String, u32)| v1::MatchSide {
        player_id: p.clone(),
        version: *v,
        kind: players
            .iter()
            .find(|x| &x.player_id == p)
            .and_then(player_kind),
    };
    vec![side(&m.spec.a), side(&m.spec.b)]
}

/// A stored player's kind, or None (logged) when its stored JSON is not a kind.
fn player_kind(p: &PlayerRow) -> Option<v1::PlayerKind> {
    let kind = kind_from_json(&p.kind_json);
    if kind.is_none() {
        tracing::error!(player_id = %p.player_id, kind_json = %p.kind_json, "stored player kind does not decode");
    }
    kind
}

/// The worker's spec of a stored match (what a replay plays again): its sides with their
/// kinds, seed and arena config.
pub fn match_spec_msg(m: &MatchRow, players: &[PlayerRow]) -> v1::MatchSpec {
    v1::MatchSpec {
        match_id: m.spec.match_id.clone(),
        sides: sides_msg(m, players),
        seed: m.spec.seed,
        arena_config_toml: m.spec.config_toml.clone(),
        config_hash: m.spec.config_hash.clone(),
        ..Default::default()
    }
}

/// The protobuf of a stored match; `players` gives the sides' kinds. A stored events summary
/// that does not decode is DATA_LOSS naming the match.
pub fn match_msg(m: &MatchRow, players: &[PlayerRow]) -> Result<v1::Match, Status> {
    let stored: Option<StoredEvents> = match m.events_json.as_deref() {
        None => None,
        Some(j) => Some(serde_json::from_str(j).map_err(|e| {
            Status::data_loss(format!(
                "match {}: stored events summary does not decode: {e}",
                m.spec.match_id
            ))
        })?),
    };
    let events = m.events_sha256.as_ref().map(|sha| {
        let ev = stored.unwrap_or_default();
        v1::EventsSummary {
            rallies: ev.rallies,
            lets: ev.lets,
            contacts: ev.contacts,
            valid_returns: ev.valid_returns,
            events_sha256: sha.clone(),
        }
    });
    Ok(v1::Match {
        match_id: m.spec.match_id.clone(),
        sides: sides_msg(m, players),
        seed: m.spec.seed,
        arena_version: m.spec.arena_version.clone(),
        config_hash: m.spec.config_hash.clone(),
        status: m.status.to_string(),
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
    })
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

/// What a page request asks for: the offset its token holds (0 for the first page) and its
/// size (0: `sizes[0]`, at most `sizes[1]`). Read `size + 1` rows and pass them to
/// [`page_reply`].
pub fn page_request(size: u32, token: &str, sizes: [u32; 2]) -> Result<(u64, u32), Status> {
    let size = match size {
        0 => sizes[0],
        n => n.min(sizes[1]),
    };
    Ok((page_start(token)?.unwrap_or(0).max(0) as u64, size))
}

/// The page of `rows` (read with a limit of `size + 1` from `offset`) and the next page's token
/// (empty on the last page).
pub fn page_reply<T>(mut rows: Vec<T>, offset: u64, size: u32) -> (Vec<T>, String) {
    let more = rows.len() > size as usize;
    rows.truncate(size as usize);
    let token = if more {
        (offset + rows.len() as u64).to_string()
    } else {
        String::new()
    };
    (rows, token)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn done(events_json: &str) -> MatchRow {
        MatchRow {
            spec: storage::NewMatch {
                match_id: "m-1".into(),
                ..Default::default()
            },
            status: storage::MatchStatus::Done,
            score: Some([11, 7]),
            winner: Some(0),
            events_json: Some(events_json.into()),
            events_sha256: Some("e".repeat(64)),
            sim_duration_s: Some(30.0),
            worker_id: None,
            attempts: 1,
            failure: None,
            created_ms: 0,
            finished_ms: Some(1),
            cursor: 1,
        }
    }

    #[test]
    fn a_stored_events_summary_round_trips_and_a_damaged_one_is_data_loss() {
        let ev = v1::EventsSummary {
            rallies: 18,
            lets: 2,
            contacts: vec![20, 17],
            valid_returns: vec![15, 12],
            events_sha256: "e".repeat(64),
        };
        let msg = match_msg(&done(&StoredEvents::of(&ev).to_json()), &[]).unwrap();
        assert_eq!(msg.events, Some(ev));
        // An evaluation job's empty summary reads as zeros.
        let empty = match_msg(&done("{}"), &[]).unwrap().events.unwrap();
        assert_eq!((empty.rallies, empty.contacts.len()), (0, 0));
        for damaged in ["{\"rallies\": -3}", "[1, 2", "{\"contacts\": \"x\"}"] {
            let err = match_msg(&done(damaged), &[]).unwrap_err();
            assert_eq!(err.code(), tonic::Code::DataLoss, "{damaged}");
            assert!(err.message().contains("m-1"), "{}", err.message());
        }
    }
}
