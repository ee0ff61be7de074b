//! `league replay MATCH_ID`: re-simulates a stored match from its spec and seed and checks that
//! the event stream's hash equals the stored one. Optionally writes one rally as CSV/JSONL or
//! renders it, through the arena's tools.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use proto::v1;
use serde_json::json;

/// `league replay` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {
    /// The match to replay.
    pub match_id: String,
    /// The league's SQLite file.
    #[arg(long, env = "LEAGUE_DB", default_value = "league.sqlite")]
    pub db: PathBuf,
    /// Also write rally `--rally` of the match (ball, every link, events) to this .csv or .jsonl.
    #[arg(long)]
    pub export: Option<PathBuf>,
    /// Also render rally `--rally` to this .gif (or a folder of PNG frames).
    #[arg(long)]
    pub render: Option<PathBuf>,
    /// Also write the match (or rally --rally) as a Rerun recording (.rrd): the table, both
    /// humanoids' collision shapes, the ball with its trail and spin, the score and the events;
    /// open it with `rerun FILE` (`pip install rerun-sdk`). Needs a build with `--features rrd`.
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// The rally to export, render or record (0 = the first serve). Default: the first for
    /// --export and --render, the whole match for --rrd.
    #[arg(long)]
    pub rally: Option<u32>,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct Replayed {
    /// The hash stored with the result.
    pub stored_sha256: String,
    /// The hash of the re-simulated event stream.
    pub replayed_sha256: String,
    /// Scores stored and replayed.
    pub stored_score: [u32; 2],
    /// Replayed score.
    pub replayed_score: [u32; 2],
}

impl Replayed {
    /// Whether the replay reproduced the stored match.
    pub fn matches(&self) -> bool {
        self.stored_sha256 == self.replayed_sha256 && self.stored_score == self.replayed_score
    }
}

/// The worker's match spec of a stored match.
pub async fn stored_spec(db: &Path, match_id: &str) -> Result<(v1::MatchSpec, storage::MatchRow)> {
    if !db.exists() {
        bail!("no league database at {}", db.display());
    }
    let store = storage::Store::open(db).await?;
    let m = store
        .get_match(&match_id.into())
        .await
        .with_context(|| format!("match {match_id}"))?;
    let roster = league::convert::Roster::all(&store).await?;
    store.close().await;
    let spec = league::convert::match_spec_msg(&m, &roster);
    Ok((spec, m))
}

/// Replays a stored match.
pub async fn replay_match(db: &Path, match_id: &str) -> Result<Replayed> {
    let (spec, m) = stored_spec(db, match_id).await?;
    if m.spec.arena_version != arena::ARENA_VERSION {
        bail!(
            "match {match_id} belongs to arena {}, but this build simulates {}: a match replays \
             only on the arena version that played it (build that version to replay it)",
            m.spec.arena_version,
            arena::ARENA_VERSION
        );
    }
    if m.status != storage::MatchStatus::Done {
        bail!(
            "match {match_id} is {}, not done: nothing to compare",
            m.status
        );
    }
    let out = tokio::task::spawn_blocking(move || worker::play_match(&spec))
        .await
        .context("replay task")??;
    Ok(Replayed {
        stored_sha256: m.events_sha256.map(String::from).unwrap_or_default(),
        replayed_sha256: out.events.events_sha256,
        stored_score: m.score.unwrap_or_default(),
        replayed_score: out.score,
    })
}

/// `league replay`.
pub async fn run(a: &ReplayArgs) -> Result<()> {
    let r = replay_match(&a.db, &a.match_id).await?;
    if a.export.is_some() || a.render.is_some() || a.rrd.is_some() {
        let (spec, _) = stored_spec(&a.db, &a.match_id).await?;
        write_rally(&spec, a, r.stored_score)?;
    }
    if a.json {
        println!(
            "{}",
            json!({"match_id": a.match_id, "reproduced": r.matches(),
                   "stored_sha256": r.stored_sha256, "replayed_sha256": r.replayed_sha256,
                   "stored_score": r.stored_score, "replayed_score": r.replayed_score})
        );
    } else {
        println!(
            "match {}: stored {:?} {}, replayed {:?} {}",
            a.match_id, r.stored_score, r.stored_sha256, r.replayed_score, r.replayed_sha256
        );
    }
    if !r.matches() {
        bail!(
            "the replay of {} does not reproduce the stored events",
            a.match_id
        );
    }
    if !a.json {
        println!("reproduced: the events hash matches");
    }
    Ok(())
}

fn write_rally(spec: &v1::MatchSpec, a: &ReplayArgs, stored_score: [u32; 2]) -> Result<()> {
    let cfg = if spec.arena_config_toml.trim().is_empty() {
        arena::ArenaConfig::default()
    } else {
        arena::ArenaConfig::from_toml(&spec.arena_config_toml)?
    };
    let robot = arena::Arena::new(cfg.clone(), spec.seed)?.robot().clone();
    let build = |i: usize| -> Result<Box<dyn arena::Controller>> {
        let kind = spec.sides.get(i).and_then(|s| s.kind.as_ref());
        let p = worker::player_spec(kind)?;
        Ok(p.build(&robot, &cfg, spec.seed.wrapping_mul(2) + i as u64)?)
    };
    if let Some(out) = &a.rrd {
        write_rrd(&cfg, spec, [build(0)?, build(1)?], a, stored_score, out)?;
    }
    if a.export.is_none() && a.render.is_none() {
        return Ok(());
    }
    let rally = a.rally.unwrap_or(0);
    let rec = arena::tools::export::record_with(&cfg, spec.seed, [build(0)?, build(1)?], rally)?;
    if let Some(out) = &a.export {
        let rows = arena::tools::export::write(&rec, out)?;
        println!("wrote {rows} rows of rally {rally} to {}", out.display());
    }
    if let Some(out) = &a.render {
        let frames = arena::tools::render::render_recording(&rec, &cfg, 25.0, out)?;
        println!(
            "rendered {frames} frames of rally {rally} to {}",
            out.display()
        );
    }
    Ok(())
}

/// `league replay --rrd`; refused, with the command that builds it, in a build without the
/// `rrd` feature.
fn write_rrd(
    cfg: &arena::ArenaConfig,
    spec: &v1::MatchSpec,
    players: arena::tools::export::Players,
    a: &ReplayArgs,
    stored_score: [u32; 2],
    out: &Path,
) -> Result<()> {
    #[cfg(not(feature = "rrd"))]
    {
        let _ = (cfg, spec, players, a, stored_score, out);
        bail!(
            "this league was built without Rerun support: build it with \
             `cargo build --release -p league-cli --features rrd`"
        )
    }
    #[cfg(feature = "rrd")]
    {
        use arena::tools::export::Span;
        let span = a.rally.map_or(Span::Match, Span::Rally);
        let title = format!("match {} (seed {})", a.match_id, spec.seed);
        let s = arena::tools::rrd::export_with(cfg, spec.seed, players, span, &title, out)?;
        println!(
            "wrote {} steps ({} body frames, {} events, points {:?}) to {}; open it with `rerun {}`",
            s.steps,
            s.body_frames,
            s.events,
            s.total_points,
            out.display(),
            out.display()
        );
        if span == Span::Match && s.total_points != stored_score {
            bail!(
                "the recording ends at points {:?}, but the stored match at {stored_score:?}",
                s.total_points
            );
        }
        Ok(())
    }
}

/// The dashboard's replayer: a stored match re-simulated by the worker's own loop into the
/// viewer's track ([`worker::replay::Track`]), its policies' checkpoints from the league's store
/// written into a cache folder of this process.
#[derive(Debug)]
pub struct TrackReplayer {
    cache: worker::checkpoints::CheckpointCache,
}

impl TrackReplayer {
    /// Caching checkpoints under `dir`.
    pub fn new(dir: impl Into<std::path::PathBuf>) -> Self {
        Self {
            cache: worker::checkpoints::CheckpointCache::new(dir),
        }
    }
}

impl league::web::Replayer for TrackReplayer {
    fn replay(&self, spec: v1::MatchSpec, checkpoints: Vec<Vec<u8>>) -> Result<Vec<u8>, String> {
        for bytes in &checkpoints {
            self.cache
                .put(bytes)
                .map_err(|e| format!("caching a checkpoint: {e}"))?;
        }
        let track = worker::replay::track(&spec, &self.cache).map_err(|e| e.to_string())?;
        serde_json::to_vec(&track).map_err(|e| e.to_string())
    }
}
