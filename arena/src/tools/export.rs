//! `arena export`: one rally as CSV or JSON lines, one row per control step: time, the ball's
//! true position, velocity and spin, every link's pose of both humanoids, and the events.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::arena::Arena;
use crate::config::ArenaConfig;
use crate::error::ArenaError;
use crate::scripted;
use crate::tools::play::describe;
use crate::world::Side;

/// One recorded control step.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Time (s since reset).
    pub t_s: f64,
    /// Ball position (world, m).
    pub ball_pos: [f64; 3],
    /// Ball velocity (m/s).
    pub ball_vel: [f64; 3],
    /// Ball spin (rad/s).
    pub ball_spin: [f64; 3],
    /// Per side, per link: position (world, m) and quaternion (x, y, z, w).
    pub links: [Vec<([f32; 3], [f32; 4])>; 2],
    /// Events of this step, described.
    pub events: Vec<String>,
}

/// A recorded rally.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Link names, in `Row::links` order.
    pub link_names: Vec<String>,
    /// For each link, the index of its parent link (None for the base).
    pub parents: Vec<Option<usize>>,
    /// The rows.
    pub rows: Vec<Row>,
    /// Arena version and config hash, for the header.
    pub provenance: String,
}

/// Most simulated seconds searched for the requested rally.
pub const SEARCH_SIM_S_MAX: f64 = 3_600.0;

/// Plays a match and records rally `rally` (0 = the first launched serve).
pub fn record(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
    rally: u32,
) -> Result<Recording, ArenaError> {
    record_with(cfg, seed, scripted_pair(cfg, seed, a, b)?, rally)
}

/// The controllers of sides A and B.
pub type Players = [Box<dyn crate::Controller>; 2];

/// The scripted players named `a` and `b` (`idle`, `tracker`) for the robot of `cfg`.
pub fn scripted_pair(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
) -> Result<Players, ArenaError> {
    let robot = Arena::new(cfg.clone(), seed)?.robot().clone();
    let by_name = |n: &str| scripted::by_name(n, &robot, cfg);
    Ok([by_name(a)?, by_name(b)?])
}

/// Plays a match between two given controllers and records rally `rally`.
pub fn record_with(
    cfg: &ArenaConfig,
    seed: u64,
    players: Players,
    rally: u32,
) -> Result<Recording, ArenaError> {
    let mut rows = Vec::new();
    let mut tree = None;
    play_span(cfg, seed, players, Span::Rally(rally), |arena, row| {
        tree.get_or_insert_with(|| arena.link_tree());
        rows.push(row);
        Ok(())
    })?;
    let (link_names, parents) = tree.unwrap_or_default();
    Ok(Recording {
        link_names,
        parents,
        rows,
        provenance: format!("{} config {} seed {seed}", crate::ARENA_VERSION, cfg.hash()),
    })
}

/// Which control steps of a match [`play_span`] hands on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Span {
    /// From the serve with this index (0 = the first launched serve) to the end of its rally.
    Rally(u32),
    /// Every step, from the first to the end of the match.
    Match,
}

/// Plays a match between two controllers and calls `each` with the arena and the row of every
/// control step in `span` (rows are streamed, not kept); returns how many it handed on.
pub fn play_span(
    cfg: &ArenaConfig,
    seed: u64,
    mut players: Players,
    span: Span,
    mut each: impl FnMut(&Arena, Row) -> Result<(), ArenaError>,
) -> Result<usize, ArenaError> {
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let mut n = 0;
    let mut recording = span == Span::Match;
    while arena.time_s() < SEARCH_SIM_S_MAX && !arena.output().done {
        let o = arena.output();
        let actions = [0, 1].map(|k| players[k].act(&o.obs[k], &o.mocap[k]));
        let out = arena.step(&actions)?;
        if let (false, Span::Rally(rally)) = (recording, span) {
            recording = out.events.iter().any(|e| {
                matches!(e.kind, crate::EventKind::Serve { serve_index, .. } if serve_index == rally)
            });
        }
        if !recording {
            continue;
        }
        let rally_ended = !out.rallies.is_empty();
        let events = out
            .events
            .iter()
            .map(|e| format!("{:.3}s {}", e.t_s, describe(&e.kind)))
            .collect();
        let (p, v, w, _) = arena.ball_truth();
        let pose = |s: Side| -> Vec<([f32; 3], [f32; 4])> {
            arena
                .link_poses(s)
                .map(|(_, q)| (q.translation.to_array(), q.rotation.to_array()))
                .collect()
        };
        let row = Row {
            t_s: arena.time_s(),
            ball_pos: p,
            ball_vel: v,
            ball_spin: w,
            links: [pose(Side::A), pose(Side::B)],
            events,
        };
        each(&arena, row)?;
        n += 1;
        if rally_ended && matches!(span, Span::Rally(_)) {
            break;
        }
    }
    if n == 0 {
        return Err(ArenaError::Config(match span {
            Span::Rally(rally) => format!("the match never reached rally {rally}"),
            Span::Match => "the match ended before its first step".into(),
        }));
    }
    Ok(n)
}

/// Writes rally `rally` to `out` (`.csv`, or JSON lines for any other extension); returns rows.
pub fn export(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
    rally: u32,
    out: &Path,
) -> Result<usize, ArenaError> {
    write(&record(cfg, seed, a, b, rally)?, out)
}

/// Writes a recording to `out` (`.csv`, or JSON lines for any other extension); returns rows.
pub fn write(rec: &Recording, out: &Path) -> Result<usize, ArenaError> {
    let io = |e: std::io::Error| ArenaError::Config(format!("{}: {e}", out.display()));
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).map_err(io)?);
    let csv = out.extension().is_some_and(|e| e == "csv");
    if csv {
        write!(
            f,
            "# {}\nt_s,ball_x,ball_y,ball_z,ball_vx,ball_vy,ball_vz,ball_wx,ball_wy,ball_wz",
            rec.provenance
        )
        .map_err(io)?;
        for side in ["A", "B"] {
            for n in &rec.link_names {
                for c in ["x", "y", "z", "qx", "qy", "qz", "qw"] {
                    write!(f, ",{side}.{n}.{c}").map_err(io)?;
                }
            }
        }
        writeln!(f, ",events").map_err(io)?;
        for r in &rec.rows {
            write!(f, "{:.4}", r.t_s).map_err(io)?;
            for v in r.ball_pos.iter().chain(&r.ball_vel).chain(&r.ball_spin) {
                write!(f, ",{v:.6}").map_err(io)?;
            }
            for side in &r.links {
                for (p, q) in side {
                    for v in p.iter().chain(q) {
                        write!(f, ",{v:.5}").map_err(io)?;
                    }
                }
            }
            writeln!(f, ",\"{}\"", r.events.join("; ")).map_err(io)?;
        }
    } else {
        for r in &rec.rows {
            let line = serde_json::json!({
                "t_s": r.t_s,
                "ball": {"pos": r.ball_pos, "vel": r.ball_vel, "spin": r.ball_spin},
                "links": {
                    "A": rec.link_names.iter().zip(&r.links[0]).map(|(n, (p, q))| (n.clone(), serde_json::json!({"pos": p, "quat": q}))).collect::<serde_json::Map<_, _>>(),
                    "B": rec.link_names.iter().zip(&r.links[1]).map(|(n, (p, q))| (n.clone(), serde_json::json!({"pos": p, "quat": q}))).collect::<serde_json::Map<_, _>>(),
                },
                "events": r.events,
            });
            writeln!(f, "{line}").map_err(io)?;
        }
    }
    f.flush().map_err(io)?;
    Ok(rec.rows.len())
}
