//! `arena play`: a local match between two scripted players, printing the event log and score.

use std::io::Write;

use crate::arena::Arena;
use crate::config::ArenaConfig;
use crate::error::ArenaError;
use crate::referee::EventKind;
use crate::scripted;
use crate::world::Side;

/// A finished local match.
#[derive(Debug, Clone)]
pub struct PlayResult {
    /// Every event, in order.
    pub events: Vec<crate::referee::Event>,
    /// Final score.
    pub score: crate::referee::Score,
    /// Rallies played (lets included).
    pub rallies: Vec<crate::referee::RallyOutcome>,
    /// Simulated time (s).
    pub sim_s: f64,
}

/// Plays a match between scripted players `a` and `b`, writing the event log to `log` when given.
/// Stops at the end of the match or after `max_sim_s` simulated seconds.
pub fn play(
    cfg: &ArenaConfig,
    seed: u64,
    a: &str,
    b: &str,
    max_sim_s: f64,
    mut log: Option<&mut dyn Write>,
) -> Result<PlayResult, ArenaError> {
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let robot = arena.robot().clone();
    let mut pa = scripted::by_name(a, &robot, cfg)?;
    let mut pb = scripted::by_name(b, &robot, cfg)?;
    let mut result = PlayResult {
        events: Vec::new(),
        score: Default::default(),
        rallies: Vec::new(),
        sim_s: 0.0,
    };
    while !arena.output().done && arena.time_s() < max_sim_s {
        let o = arena.output();
        let actions = [
            pa.act(&o.obs[0], &o.mocap[0]),
            pb.act(&o.obs[1], &o.mocap[1]),
        ];
        let out = arena.step(&actions)?;
        for e in &out.events {
            if let Some(w) = log.as_mut() {
                let _ = writeln!(w, "{:8.3}s  {}", e.t_s, describe(&e.kind));
            }
        }
        result.events.extend_from_slice(&out.events);
        result.rallies.extend_from_slice(&out.rallies);
        result.score = out.score;
    }
    result.sim_s = arena.time_s();
    Ok(result)
}

fn name(s: Side) -> &'static str {
    match s {
        Side::A => "A",
        Side::B => "B",
    }
}

/// One line for an event.
pub fn describe(k: &EventKind) -> String {
    match *k {
        EventKind::Serve {
            server,
            serve_index,
        } => format!("serve #{serve_index} from {}", name(server)),
        EventKind::Contact { player, legal } => {
            format!(
                "contact {}{}",
                name(player),
                if legal { "" } else { " (illegal)" }
            )
        }
        EventKind::Bounce { side } => format!("bounce on {}'s half", name(side)),
        EventKind::Net => "net".into(),
        EventKind::Floor => "floor".into(),
        EventKind::BodyHit { player } => format!("ball hits {}'s body", name(player)),
        EventKind::TableTouch { player } => format!("{} touches the table", name(player)),
        EventKind::Fall { player } => format!("{} falls", name(player)),
        EventKind::ValidReturn { player } => format!("valid return by {}", name(player)),
        EventKind::Let { reason } => format!("let ({reason:?})"),
        EventKind::Point { winner, reason } => format!("POINT {} ({reason:?})", name(winner)),
        EventKind::GameWon { winner, games } => {
            format!("GAME {} (games {}-{})", name(winner), games[0], games[1])
        }
        EventKind::MatchWon { winner } => format!("MATCH {}", name(winner)),
    }
}
