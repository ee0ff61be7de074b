//! The edge between the store's rows and the protobuf messages: typed errors to canonical
//! status codes, stored player kinds to and from their JSON, rows to messages, and pages.

use proto::v1::{self, player_kind::Kind};
use storage::{
    MatchRow, PlayerId, PlayerRow, PlayerVersion, RatingRow, Sha256, Store, StoreError, VersionRow,
};
use tonic::Status;
use vocab::PlayerKind;

/// A request's SHA-256 field as the type: text that is not 64 lowercase hex digits is
/// INVALID_ARGUMENT naming the field.
pub fn sha256_arg(field: &str, text: &str) -> Result<Sha256, Status> {
    text.parse().map_err(|_: vocab::KindError| {
        Status::invalid_argument(format!(
            "{field} must be 64 lowercase hex digits (got {} bytes)",
            text.len()
        ))
    })
}

/// An optional SHA-256 field: empty is None (a report without events), else as
/// [`sha256_arg`].
pub fn sha256_opt_arg(field: &str, text: &str) -> Result<Option<Sha256>, Status> {
    if text.is_empty() {
        Ok(None)
    } else {
        sha256_arg(field, text).map(Some)
    }
}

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

/// The stored JSON of a player kind ([`vocab::PlayerKind`]'s): a malformed kind (no kind, a
/// negative or non-finite skill noise, an unknown shot policy, a hash that is not 64 lowercase
/// hex digits) is INVALID_ARGUMENT.
pub fn kind_to_json(kind: &v1::PlayerKind) -> Result<String, Status> {
    PlayerKind::try_from(kind)
        .map(|k| k.to_json())
        .map_err(|e| Status::invalid_argument(e.to_string()))
}

/// The player kind of stored JSON (None when it is not one).
pub fn kind_from_json(s: &str) -> Option<v1::PlayerKind> {
    PlayerKind::from_json(s).ok().map(|k| (&k).into())
}

/// The protobuf of a stored player.
pub fn player_msg(p: &PlayerRow) -> v1::Player {
    v1::Player {
        player_id: p.player_id.to_string(),
        name: p.name.clone(),
        role: p.role.to_string(),
        kind: player_kind(p),
        current_version: p.current_version,
        retired: p.retired,
        created_ms: p.created_ms,
        latest_version: p.latest_version,
    }
}

/// The players some matches name, with every version's checkpoint: what each side plays.
#[derive(Debug, Clone, Default)]
pub struct Roster {
    /// The players.
    pub players: Vec<PlayerRow>,
    versions: Vec<VersionRow>,
}

impl Roster {
    /// Every player of `store`.
    pub async fn all(store: &Store) -> Result<Self, StoreError> {
        Self::with_versions(store, store.list_players().await?).await
    }

    /// The players `ids` (each once, in any order).
    pub async fn of(store: &Store, ids: &[&PlayerId]) -> Result<Self, StoreError> {
        if ids.is_empty() {
            return Ok(Self::default());
        }
        Self::with_versions(store, store.players_by_id(ids).await?).await
    }

    async fn with_versions(store: &Store, players: Vec<PlayerRow>) -> Result<Self, StoreError> {
        let ids: Vec<&PlayerId> = players.iter().map(|p| &p.player_id).collect();
        let versions = store.versions_of(&ids).await?;
        Ok(Self { players, versions })
    }

    /// The kind version `version` of player `player_id` plays: the player's stored kind, and
    /// for a policy the checkpoint that version published (each version is its own
    /// checkpoint; the stored kind names the first). None for a player not here, or (logged)
    /// a stored kind that does not decode.
    pub fn kind_at(&self, side: &PlayerVersion) -> Option<v1::PlayerKind> {
        let p = self.players.iter().find(|p| p.player_id == side.player)?;
        let mut kind = player_kind(p)?;
        if let Some(Kind::Policy(params)) = kind.kind.as_mut()
            && let Some(sha) = self
                .versions
                .iter()
                .find(|v| v.player_id == side.player && v.version == side.version)
                .and_then(|v| v.checkpoint_sha256.clone())
        {
            params.checkpoint_sha256 = sha.into_string();
        }
        Some(kind)
    }
}

/// The sides of a stored match, each with the kind of its player at its version
/// ([`Roster::kind_at`]).
pub fn sides_msg(m: &MatchRow, roster: &Roster) -> Vec<v1::MatchSide> {
    let side = |s: &PlayerVersion| v1::MatchSide {
        player_id: s.player.to_string(),
        version: s.version,
        kind: roster.kind_at(s),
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
pub fn match_spec_msg(m: &MatchRow, roster: &Roster) -> v1::MatchSpec {
    v1::MatchSpec {
        match_id: m.spec.match_id.to_string(),
        sides: sides_msg(m, roster),
        seed: m.spec.seed,
        arena_config_toml: m.spec.config_toml.clone(),
        config_hash: m.spec.config_hash.clone(),
        ..Default::default()
    }
}

/// The protobuf of a stored match; `roster` gives the sides' kinds (a stored events summary
/// that does not decode is the store's `CorruptColumn`, DATA_LOSS naming the match).
pub fn match_msg(m: &MatchRow, roster: &Roster) -> v1::Match {
    let events = m
        .events_sha256
        .as_ref()
        .map(|sha| v1::EventsSummary::of(m.events.clone().unwrap_or_default(), sha.to_string()));
    v1::Match {
        match_id: m.spec.match_id.to_string(),
        sides: sides_msg(m, roster),
        seed: m.spec.seed,
        arena_version: m.spec.arena_version.clone(),
        config_hash: m.spec.config_hash.clone(),
        status: m.status.to_string(),
        score: m.score.map(|s| s.to_vec()).unwrap_or_default(),
        winner: m.winner.unwrap_or(0) as u32,
        events,
        sim_duration_s: m.sim_duration_s.unwrap_or(0.0),
        worker_id: m
            .worker_id
            .as_ref()
            .map(|w| w.to_string())
            .unwrap_or_default(),
        attempts: m.attempts,
        failure: m.failure.clone().unwrap_or_default(),
        created_ms: m.created_ms,
        finished_ms: m.finished_ms.unwrap_or(0),
        trajectory_player_ids: m.spec.trajectories.iter().map(|p| p.to_string()).collect(),
        code_revision: m.spec.code_revision.clone(),
    }
}

/// The protobuf of a rating row with its Bradley-Terry fit (zero and no interval until one
/// covers it).
pub fn rating_msg(x: &RatingRow, fit: Option<crate::ratings::BtRating>) -> v1::Rating {
    let (bt, lo, hi) = fit.map_or((0.0, None, None), |f| (f.rating, f.lo95, f.hi95));
    v1::Rating {
        player_id: x.player_id.to_string(),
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
        bt_fitted: fit.is_some(),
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

    fn done(events: storage::EventsSummary) -> MatchRow {
        MatchRow {
            spec: storage::NewMatch {
                match_id: "m-1".into(),
                ..Default::default()
            },
            status: storage::MatchStatus::Done,
            score: Some([11, 7]),
            winner: Some(0),
            events: Some(events),
            events_sha256: Some("e".repeat(64).parse().unwrap()),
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
    fn a_stored_events_summary_round_trips() {
        let ev = v1::EventsSummary {
            rallies: 18,
            lets: 2,
            contacts: vec![20, 17],
            valid_returns: vec![15, 12],
            events_sha256: "e".repeat(64),
            falls: vec![1, 0],
        };
        let msg = match_msg(&done((&ev).into()), &Roster::default());
        assert_eq!(msg.events, Some(ev));
        // An evaluation job's empty summary reads as zeros.
        let empty = match_msg(&done(Default::default()), &Roster::default())
            .events
            .unwrap();
        assert_eq!((empty.rallies, empty.contacts.len()), (0, 0));
    }
}
