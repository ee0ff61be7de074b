//! Rerun recordings (`.rrd`, opened with `rerun FILE` from `pip install rerun-sdk`): the table
//! and net, both humanoids' collision shapes posed at every frame, their skeletons, the ball
//! with its trail and spin, the points of each side as a time series and every event as a text log, on a
//! `sim_time` timeline. Built with the `rrd` cargo feature.

use std::path::Path;

use rapier3d::math::{Rotation, Vector};
use rerun::{
    Arrows3D, Boxes3D, Capsules3D, Color, Cylinders3D, Ellipsoids3D, LineStrips3D, Points3D,
    RecordingStream, Scalars, SeriesLines, TextLog, Transform3D, ViewCoordinates,
};

use crate::arena::{Arena, LinkShape, ShapeKind};
use crate::config::ArenaConfig;
use crate::error::ArenaError;
use crate::tools::export::{Players, Row, Span, play_span, scripted_pair};
use crate::world::Side;

/// Rerun application id of the recordings this module writes.
pub const APPLICATION_ID: &str = "tt-league";

/// Most frames per second of simulated time at which the humanoids are logged (the ball is
/// logged at every control step): 50, the arena's default control rate (TTRL's 50 Hz), so by
/// default every step is a frame; a config with a faster control rate is thinned to it.
pub const BODY_FPS: f64 = 50.0;

/// Seconds of ball path drawn behind the ball: 0.5, about one flight from racket to table.
pub const TRAIL_S: f64 = 0.5;

/// Metres drawn per rad/s of ball spin: 0.5 mm, so a 150 rad/s topspin is a 7.5 cm arrow.
pub const SPIN_M_PER_RAD_S: f32 = 0.000_5;

/// Thickness of the drawn table top (m).
const TABLE_TOP_M: f32 = 0.03;

/// What a recording holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RrdSummary {
    /// Control steps recorded (the ball's frames).
    pub steps: usize,
    /// Frames of the humanoids (at [`BODY_FPS`]).
    pub body_frames: usize,
    /// Events logged.
    pub events: usize,
    /// Points of A and B over the match at the last recorded step.
    pub total_points: [u32; 2],
}

/// Plays `a` against `b` (scripted players by name) and writes `span` of it to `out`.
pub fn export(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
    span: Span,
    out: &Path,
) -> Result<RrdSummary, ArenaError> {
    let title = format!("{a} vs {b}, seed {seed}");
    export_with(
        cfg,
        seed,
        scripted_pair(cfg, seed, a, b)?,
        span,
        &title,
        out,
    )
}

/// Plays two given controllers and writes `span` of the match to `out` as a Rerun recording
/// named `title`.
pub fn export_with(
    cfg: &ArenaConfig,
    seed: u64,
    players: Players,
    span: Span,
    title: &str,
    out: &Path,
) -> Result<RrdSummary, ArenaError> {
    let rerun_err =
        |e: &dyn std::fmt::Display| ArenaError::Config(format!("{}: {e}", out.display()));
    let rec = rerun::RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_name(title)
        .save(out)
        .map_err(|e| rerun_err(&e))?;
    let mut writer = Writer::new(rec, cfg);
    writer.scene(cfg).map_err(|e| rerun_err(&e))?;
    play_span(cfg, seed, players, span, |arena, row| {
        writer.row(arena, &row).map_err(|e| rerun_err(&e))
    })?;
    writer.rec.flush_blocking().map_err(|e| rerun_err(&e))?;
    Ok(writer.summary)
}

/// Logs rows into a recording.
struct Writer {
    rec: RecordingStream,
    /// Link names, once the first row has come.
    links: Vec<String>,
    parents: Vec<Option<usize>>,
    /// The ball's recent path: (time, position).
    trail: std::collections::VecDeque<(f64, [f32; 3])>,
    /// Time of the last humanoid frame.
    last_body_s: f64,
    ball_radius_m: f32,
    summary: RrdSummary,
}

type Logged = Result<(), rerun::RecordingStreamError>;

const SIDES: [(Side, &str, [u8; 3]); 2] = [
    (Side::A, "A", [220, 90, 60]),
    (Side::B, "B", [70, 130, 220]),
];

impl Writer {
    fn new(rec: RecordingStream, cfg: &ArenaConfig) -> Self {
        Self {
            rec,
            links: Vec::new(),
            parents: Vec::new(),
            trail: Default::default(),
            last_body_s: f64::NEG_INFINITY,
            ball_radius_m: cfg.ball.radius_m as f32,
            summary: RrdSummary {
                steps: 0,
                body_frames: 0,
                events: 0,
                total_points: [0, 0],
            },
        }
    }

    /// The static scene: axes, table with its lines, net.
    fn scene(&self, cfg: &ArenaConfig) -> Logged {
        let t = &cfg.table;
        let (l, w, h) = (t.length_m as f32, t.width_m as f32, t.height_m as f32);
        self.rec
            .log_static("world", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
        self.rec.log_static(
            "world/table",
            &Boxes3D::from_centers_and_half_sizes(
                [[0.0, 0.0, h - TABLE_TOP_M / 2.0]],
                [[l / 2.0, w / 2.0, TABLE_TOP_M / 2.0]],
            )
            .with_colors([Color::from_rgb(20, 60, 120)])
            .with_fill_mode(rerun::FillMode::Solid),
        )?;
        let z = h + 0.001;
        let (x, y) = (l / 2.0, w / 2.0);
        self.rec.log_static(
            "world/table/lines",
            &LineStrips3D::new([
                vec![[-x, -y, z], [x, -y, z], [x, y, z], [-x, y, z], [-x, -y, z]],
                vec![[-x, 0.0, z], [x, 0.0, z]],
            ])
            .with_colors([Color::from_rgb(240, 240, 240)])
            .with_radii([0.005]),
        )?;
        let net_half_w = w / 2.0 + t.net_overhang_m as f32;
        let net_h = t.net_height_m as f32;
        self.rec.log_static(
            "world/net",
            &Boxes3D::from_centers_and_half_sizes(
                [[0.0, 0.0, h + net_h / 2.0]],
                [[0.002, net_half_w, net_h / 2.0]],
            )
            .with_colors([Color::from_unmultiplied_rgba(230, 230, 230, 160)])
            .with_fill_mode(rerun::FillMode::Solid),
        )?;
        self.rec.log_static(
            "score",
            &SeriesLines::new()
                .with_names(SIDES.map(|(_, name, _)| format!("points of {name}")))
                .with_colors(SIDES.map(|(_, _, [r, g, b])| Color::from_rgb(r, g, b))),
        )
    }

    /// The humanoids' shapes, logged once in each link's frame.
    fn shapes(&mut self, arena: &Arena) -> Logged {
        (self.links, self.parents) = arena.link_tree();
        for (side, name, rgb) in SIDES {
            let color = Color::from_rgb(rgb[0], rgb[1], rgb[2]);
            for (j, s) in arena.link_shapes(side).iter().enumerate() {
                let path = format!("world/{name}/{}/shape{j}", self.links[s.link]);
                log_shape(&self.rec, &path, s, color)?;
            }
        }
        Ok(())
    }

    fn row(&mut self, arena: &Arena, row: &Row) -> Logged {
        if self.links.is_empty() {
            self.shapes(arena)?;
        }
        self.rec.set_duration_secs("sim_time", row.t_s);
        let ball = row.ball_pos.map(|v| v as f32);
        self.rec.log(
            "world/ball",
            &Points3D::new([ball])
                .with_radii([self.ball_radius_m])
                .with_colors([Color::from_rgb(255, 150, 20)]),
        )?;
        self.trail.push_back((row.t_s, ball));
        while self
            .trail
            .front()
            .is_some_and(|&(t, _)| t < row.t_s - TRAIL_S)
        {
            self.trail.pop_front();
        }
        self.rec.log(
            "world/ball/trail",
            &LineStrips3D::new([self.trail.iter().map(|&(_, p)| p).collect::<Vec<_>>()])
                .with_radii([0.003])
                .with_colors([Color::from_unmultiplied_rgba(255, 150, 20, 140)]),
        )?;
        self.rec.log(
            "world/ball/spin",
            &Arrows3D::from_vectors([row.ball_spin.map(|w| w as f32 * SPIN_M_PER_RAD_S)])
                .with_origins([ball])
                .with_colors([Color::from_rgb(200, 40, 200)]),
        )?;
        for e in &row.events {
            self.rec.log("events", &TextLog::new(e.as_str()))?;
            self.summary.events += 1;
        }
        let score = arena.output().score.total_points;
        if self.summary.steps == 0 || score != self.summary.total_points {
            self.rec.log("score", &Scalars::new(score.map(f64::from)))?;
        }
        self.summary.total_points = score;
        self.summary.steps += 1;
        if row.t_s - self.last_body_s >= 1.0 / BODY_FPS - 1e-9 || !row.events.is_empty() {
            self.last_body_s = row.t_s;
            self.bodies(row)?;
            self.summary.body_frames += 1;
        }
        Ok(())
    }

    /// Each link's pose, and the skeleton from each link to its parent.
    fn bodies(&self, row: &Row) -> Logged {
        for (s, (_, name, rgb)) in SIDES.iter().enumerate() {
            let poses = &row.links[s];
            for (link, (p, q)) in self.links.iter().zip(poses) {
                self.rec.log(
                    format!("world/{name}/{link}"),
                    &Transform3D::from_translation_rotation(*p, rerun::Quaternion::from_xyzw(*q)),
                )?;
            }
            let bones = self
                .parents
                .iter()
                .enumerate()
                .filter_map(|(i, p)| p.map(|p| vec![poses[p].0, poses[i].0]));
            self.rec.log(
                format!("world/{name}/skeleton"),
                &LineStrips3D::new(bones)
                    .with_radii([0.004])
                    .with_colors([Color::from_rgb(rgb[0], rgb[1], rgb[2])]),
            )?;
        }
        Ok(())
    }
}

/// One collision shape, static, in its link's frame (Rerun's capsules and cylinders lie along
/// +z; the arena's capsules run between two points and its cylinders along y).
fn log_shape(rec: &RecordingStream, path: &str, s: &LinkShape, color: Color) -> Logged {
    let at = s.local.translation;
    let rot = s.local.rotation;
    let quat = |q: Rotation| rerun::Quaternion::from_xyzw(q.to_array());
    match s.shape {
        ShapeKind::Ball { radius_m } => rec.log_static(
            path,
            &Ellipsoids3D::from_centers_and_radii([at.to_array()], [radius_m])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        ShapeKind::Cuboid { half_extents_m } => rec.log_static(
            path,
            &Boxes3D::from_centers_and_half_sizes([at.to_array()], [half_extents_m])
                .with_quaternions([quat(rot)])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        ShapeKind::Capsule { a_m, b_m, radius_m } => {
            let (a, b) = (Vector::from_array(a_m), Vector::from_array(b_m));
            let axis = b - a;
            let along = Rotation::from_rotation_arc(Vector::Z, axis.normalize_or(Vector::Z));
            rec.log_static(
                path,
                &Capsules3D::from_lengths_and_radii([axis.length()], [radius_m])
                    .with_translations([(at + rot * a).to_array()])
                    .with_quaternions([quat(rot * along)])
                    .with_colors([color])
                    .with_fill_mode(rerun::FillMode::Solid),
            )
        }
        ShapeKind::Cylinder {
            half_height_m,
            radius_m,
        } => rec.log_static(
            path,
            &Cylinders3D::from_lengths_and_radii([2.0 * half_height_m], [radius_m])
                .with_centers([at.to_array()])
                .with_quaternions([quat(
                    rot * Rotation::from_rotation_arc(Vector::Z, Vector::Y),
                )])
                .with_colors([color])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
    }
}

/// What a recording file holds, read back by Rerun's own decoder: rows logged per entity path.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RrdContents {
    /// The recording's application id.
    pub application_id: Option<String>,
    /// Rows per entity path, sorted by path.
    pub rows: std::collections::BTreeMap<String, usize>,
}

/// Decodes a recording file (any `.rrd` Rerun wrote).
pub fn read(path: &Path) -> Result<RrdContents, ArenaError> {
    use rerun::log::{Chunk, LogMsg};
    let err = |e: &dyn std::fmt::Display| ArenaError::Config(format!("{}: {e}", path.display()));
    let file = std::fs::File::open(path).map_err(|e| err(&e))?;
    let messages = re_log_encoding::Decoder::<LogMsg>::decode_eager(std::io::BufReader::new(file))
        .map_err(|e| err(&e))?;
    let mut out = RrdContents::default();
    for msg in messages {
        match msg.map_err(|e| err(&e))? {
            LogMsg::SetStoreInfo(info) => {
                out.application_id = Some(info.info.application_id().to_string());
            }
            LogMsg::ArrowMsg(_, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| err(&e))?;
                *out.rows.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
            }
            LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rally_becomes_a_recording_rerun_reads_back() {
        let dir = std::env::temp_dir().join(format!("arena-rrd-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("rally.rrd");
        let cfg = ArenaConfig::default();
        let s = export(&cfg, 1, "tracker", "tracker", Span::Rally(0), &out).unwrap();
        assert!(s.steps > 10, "{s:?}");
        assert!(s.body_frames > 0 && s.body_frames <= s.steps, "{s:?}");
        assert!(s.events >= 2, "a serve and its end: {s:?}");
        let got = read(&out).unwrap();
        assert_eq!(got.application_id.as_deref(), Some(APPLICATION_ID));
        let rows = |p: &str| got.rows.get(p).copied().unwrap_or(0);
        assert_eq!(rows("/world/ball"), s.steps, "{:?}", got.rows.keys());
        assert_eq!(rows("/events"), s.events);
        assert!(rows("/world/table") >= 1 && rows("/world/net") >= 1);
        let arena = Arena::new(cfg.clone(), 1).unwrap();
        let (links, _) = arena.link_tree();
        for (side, name, _) in SIDES {
            let shapes = arena.link_shapes(side);
            assert!(shapes.len() > 10, "{} shapes", shapes.len());
            for (j, sh) in shapes.iter().enumerate() {
                assert_eq!(
                    rows(&format!("/world/{name}/{}/shape{j}", links[sh.link])),
                    1
                );
            }
            for l in &links {
                assert_eq!(rows(&format!("/world/{name}/{l}")), s.body_frames, "{l}");
            }
        }
        assert!(read(&dir.join("missing.rrd")).is_err());
        std::fs::write(dir.join("junk.rrd"), b"not a recording").unwrap();
        assert!(read(&dir.join("junk.rrd")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
