//! A stored match re-simulated into a track a viewer can animate: the table, both humanoids'
//! link positions and the ball at a fixed frame rate, every event with its time, and the score
//! after each point. The match is played again from its spec and seed by the same loop as a
//! worker plays it, so the replayed events hash equals the stored one (it is returned beside
//! the track to prove it).

use arena::{Arena, Event, EventKind, Side};
use serde::Serialize;

use crate::{PlayError, StepObserver, checkpoints, v1};

/// Frames per second of simulated time in a track (the arena's control steps are thinned to
/// it): 25, smooth enough to follow a 5-10 m/s ball at a viewer's slowest speeds.
pub const TRACK_FPS: f64 = 25.0;

/// Most frames in a track; later frames are left out (events and scores are kept) and the
/// track says `truncated`: 15,000 frames, 10 minutes of play at [`TRACK_FPS`], about 14 MB of
/// JSON (a game to 11 between planners is about 70 s: 1.7 MB).
pub const TRACK_FRAMES_MAX: usize = 15_000;

/// Millimetres: the resolution positions are kept at (about 1 kB of JSON per frame of two
/// 32-link humanoids).
const MM: f32 = 1_000.0;

/// The table as a viewer draws it (m).
#[derive(Debug, Clone, Serialize)]
pub struct TableShape {
    /// Length along x.
    pub length_m: f64,
    /// Width along y.
    pub width_m: f64,
    /// Height of the playing surface.
    pub height_m: f64,
    /// Net height above the surface.
    pub net_height_m: f64,
    /// Net overhang beyond each side line.
    pub net_overhang_m: f64,
}

/// An event of the track, at its time.
#[derive(Debug, Clone, Serialize)]
pub struct TrackEvent {
    /// Simulated time (s).
    pub t_s: f64,
    /// The arena's event (its JSON form: `{"kind": ..., ...}`).
    pub event: EventKind,
}

/// A match as a viewer animates it.
#[derive(Debug, Clone, Serialize)]
pub struct Track {
    /// The match.
    pub match_id: String,
    /// Arena version that simulated it.
    pub arena_version: String,
    /// The table.
    pub table: TableShape,
    /// Link names, in the order of each frame's link positions.
    pub link_names: Vec<String>,
    /// Each link's parent link (index into `link_names`; none for the root): a viewer draws a
    /// segment from each link to its parent.
    pub parents: Vec<Option<usize>>,
    /// Seconds between frames.
    pub frame_dt_s: f64,
    /// Each frame's time (s): every `frame_dt_s`, plus the step that ends each point.
    pub t_s: Vec<f64>,
    /// The ball per frame: x, y, z (mm), flattened.
    pub ball_mm: Vec<i32>,
    /// Side A's links per frame: x, y, z (mm) of each link in `link_names` order, flattened.
    pub a_mm: Vec<i32>,
    /// Side B's links, as `a_mm`.
    pub b_mm: Vec<i32>,
    /// Every event.
    pub events: Vec<TrackEvent>,
    /// The match score (points of A and B) from each point on: (time, score).
    pub scores: Vec<(f64, [u32; 2])>,
    /// Whether frames after [`TRACK_FRAMES_MAX`] were left out.
    pub truncated: bool,
    /// The replayed events hash (equals the stored one when the replay is faithful).
    pub events_sha256: String,
    /// The replayed final score.
    pub score: [u32; 2],
}

fn mm(v: f32) -> i32 {
    (v * MM).round() as i32
}

/// Records a track step by step.
struct Recorder {
    track: Track,
    every: u64,
    step: u64,
}

impl Recorder {
    fn new(arena: &Arena, match_id: &str) -> Self {
        let cfg = arena.config();
        let t = &cfg.table;
        let (link_names, parents) = arena.link_tree();
        let dt = cfg.physics.control_dt_s();
        let every = ((1.0 / TRACK_FPS) / dt).round().max(1.0) as u64;
        Self {
            track: Track {
                match_id: match_id.to_string(),
                arena_version: arena::ARENA_VERSION.into(),
                table: TableShape {
                    length_m: t.length_m,
                    width_m: t.width_m,
                    height_m: t.height_m,
                    net_height_m: t.net_height_m,
                    net_overhang_m: t.net_overhang_m,
                },
                link_names,
                parents,
                frame_dt_s: dt * every as f64,
                t_s: Vec::new(),
                ball_mm: Vec::new(),
                a_mm: Vec::new(),
                b_mm: Vec::new(),
                events: Vec::new(),
                scores: vec![(0.0, [0, 0])],
                truncated: false,
                events_sha256: String::new(),
                score: [0, 0],
            },
            every,
            step: 0,
        }
    }

    fn observe(&mut self, arena: &Arena, events: &[Event]) {
        let t = &mut self.track;
        for e in events {
            t.events.push(TrackEvent {
                t_s: e.t_s,
                event: e.kind,
            });
            if matches!(e.kind, EventKind::Point { .. }) {
                t.scores.push((e.t_s, arena.output().score.total_points));
            }
        }
        self.step += 1;
        // Every `every`-th step, and every step that ends a point: the last frame shows the
        // final score.
        let point = events
            .iter()
            .any(|e| matches!(e.kind, EventKind::Point { .. }));
        if !(self.step - 1).is_multiple_of(self.every) && !point {
            return;
        }
        if t.t_s.len() >= TRACK_FRAMES_MAX {
            t.truncated = true;
            return;
        }
        t.t_s.push(arena.time_s());
        let (p, ..) = arena.ball_truth();
        t.ball_mm.extend(p.iter().map(|x| mm(*x as f32)));
        for (side, out) in [(Side::A, &mut t.a_mm), (Side::B, &mut t.b_mm)] {
            for (_, pose) in arena.link_poses(side) {
                out.extend(pose.translation.to_array().iter().map(|x| mm(*x)));
            }
        }
    }
}

/// Re-simulates `spec` (policies from `cache`) into a track.
pub fn track(
    spec: &v1::MatchSpec,
    cache: &checkpoints::CheckpointCache,
) -> Result<Track, PlayError> {
    let mut rec: Option<Recorder> = None;
    let mut observe = |arena: &Arena, events: &[Event]| {
        rec.get_or_insert_with(|| Recorder::new(arena, &spec.match_id))
            .observe(arena, events);
    };
    let observer: StepObserver<'_> = &mut observe;
    let (out, _) = crate::play_match_chunked(
        spec,
        cache,
        &crate::PolicyNets::new(),
        crate::TRAJECTORY_CHUNK_STEPS,
        Some(observer),
    )?;
    let mut track = rec
        .ok_or_else(|| PlayError::Spec("the match has no step".into()))?
        .track;
    track.events_sha256 = out.events.events_sha256;
    track.score = out.score;
    Ok(track)
}
