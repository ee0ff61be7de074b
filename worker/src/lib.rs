//! League workers: processes on any machine that lease matches, play them on the arena and
//! report results.
//!
//! - [`play_match`] turns a leased match spec into a result through the one player factory
//!   (`player::PlayerSpec`), with the event stream's hash so the league can replay and check it.
//! - [`eval`]: evaluation jobs (a player against the serve machine under a named condition).
//! - [`checkpoints`]: checkpoints cached by content hash, verified on every read.
//! - [`play_match_recorded`] also records the trajectories of the sides the spec asks for;
//!   [`play_match_served`] batches the forward passes of every policy across the arenas a
//!   worker runs ([`policy_nets`]), without changing a bit of any match.
//! - [`client`] is the leasing loop: register, lease as many matches as slots, play them in
//!   parallel, heartbeat, upload trajectories, report, reconnect with backoff, stop cleanly.

pub mod checkpoints;
pub mod client;
pub mod eval;
pub mod metrics;
pub mod outbox;
pub mod replay;

use arena::Controller;
use arena::{Arena, ArenaConfig, EventKind, RallyResult};
use player::batched::BatchedNet;
use player::learned::{Decision, PolicyPlayer};
use player::signals::{SIGNALS_DIM, SignalProbe, StepSignals};
use player::{PlayerError, PlayerSpec};
use proto::v1::{self, player_kind::Kind};
use sha2::{Digest, Sha256};
use thiserror::Error;

/// Mixed into a match seed for a learning side's action noise, so it is independent of the
/// arena's and the planner's randomness drawn from the same seed.
pub const EXPLORATION_SEED_SALT: u64 = 0x9e37_79b9_7f4a_7c15;

/// Longest simulated match (s): a cap so a stuck match cannot hold a core forever.
pub const MATCH_SIM_S_MAX: f64 = 3_600.0;

/// Why a match could not be played.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PlayError {
    /// The spec is malformed.
    #[error("invalid match spec: {0}")]
    Spec(String),
    /// The arena refused it.
    #[error(transparent)]
    Arena(#[from] arena::ArenaError),
    /// It did not finish within [`MATCH_SIM_S_MAX`].
    #[error("the match did not finish within {0} s of simulated time")]
    TooLong(f64),
    /// A checkpoint it needs is not in the cache (its fetch failed: worth another try).
    #[error("checkpoint {0} is not cached")]
    CheckpointMissing(String),
}

impl PlayError {
    /// Whether another worker would fail the same way (the arena is deterministic): everything
    /// but a checkpoint that could not be fetched.
    pub fn is_deterministic(&self) -> bool {
        !matches!(self, Self::CheckpointMissing(_))
    }
}

/// A played match, ready to report.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchOutcome {
    /// Points of A and B over the match.
    pub score: [u32; 2],
    /// 0 = A, 1 = B.
    pub winner: u32,
    /// The events summary, with the event stream's SHA-256.
    pub events: v1::EventsSummary,
    /// Simulated duration (s).
    pub sim_duration_s: f64,
    /// The arena version and config hash it ran under.
    pub arena_version: String,
    /// Config hash.
    pub config_hash: String,
}

/// The player spec of a protobuf player kind; policies are read from the default checkpoint
/// cache ([`checkpoints::CheckpointCache::default_dir`]).
pub fn player_spec(kind: Option<&v1::PlayerKind>) -> Result<PlayerSpec, PlayError> {
    player_spec_in(
        kind,
        &checkpoints::CheckpointCache::new(checkpoints::CheckpointCache::default_dir()),
    )
}

/// [`player_spec`] reading policies from `cache` (which must already hold them: the leasing
/// loop fetches every checkpoint of a lease before playing it).
pub fn player_spec_in(
    kind: Option<&v1::PlayerKind>,
    cache: &checkpoints::CheckpointCache,
) -> Result<PlayerSpec, PlayError> {
    let kind = kind.ok_or_else(|| PlayError::Spec("a side has no player kind".into()))?;
    let kind = vocab::PlayerKind::try_from(kind).map_err(|e| PlayError::Spec(e.to_string()))?;
    match &kind {
        vocab::PlayerKind::Policy { checkpoint_sha256 } => {
            let sha = checkpoint_sha256.as_str();
            let bytes = cache
                .local(sha)
                .ok_or_else(|| PlayError::CheckpointMissing(sha.to_string()))?;
            PlayerSpec::policy(&bytes, Some(sha)).map_err(|e| PlayError::Spec(e.to_string()))
        }
        scripted => PlayerSpec::of_kind(scripted).map_err(|e| PlayError::Spec(e.to_string())),
    }
}

/// Most steps per uploaded trajectory chunk: about 1 MB of observations for a 29-joint
/// humanoid, well under the league's 4 MiB message limit.
pub const TRAJECTORY_CHUNK_STEPS: usize = 2_048;

/// A chunk is cut at the first rally end after this many steps, so most chunks end with an
/// episode end; one cut by [`TRAJECTORY_CHUNK_STEPS`] mid-rally carries the value of the
/// observation after it (`bootstrap_value`).
pub const TRAJECTORY_CHUNK_STEPS_MIN: usize = TRAJECTORY_CHUNK_STEPS / 2;

/// A seat of a match: a policy that explores and records what it did (a learner's side of a
/// training match), or any other controller.
enum Seat {
    Learning(Box<PolicyPlayer>),
    Other(Box<dyn Controller>),
}

impl Seat {
    fn act(
        &mut self,
        obs: &arena::Observation,
        mocap: &[arena::mocap::MocapSample],
    ) -> arena::Action {
        match self {
            Seat::Learning(p) => p.act(obs, mocap),
            Seat::Other(c) => c.act(obs, mocap),
        }
    }

    fn policy(&self) -> Option<&PolicyPlayer> {
        match self {
            Seat::Learning(p) => Some(p),
            Seat::Other(_) => None,
        }
    }
}

/// One side's trajectory as it is recorded, cut into chunks.
///
/// A learning policy's steps carry its network input, sampled action, mean, log-probability and
/// value; a scripted player's carry its flat observation and action with log-probability and
/// value 0. Every step carries the physics signals ([`player::signals::StepSignals`]) and the
/// sparse point signal as its reward (+1 when the side wins a point, -1 when it loses one, on the
/// step the rally ends; `done` marks every rally end). Shaped rewards are the learner's to
/// compute from the signals.
///
/// A strike-residual policy decides once per ball, so its rows are balls, not steps: a
/// decision is held open until its ball is decided, by this side's valid return or by the
/// rally's end, and sent as one row whose signals fold those of every step from the decision
/// on ([`StepSignals::fold`]), with `done` set (each ball is its own episode) and the point
/// signals of the window summed as its reward. A ball whose rally ends in a let decides
/// nothing and is left out, as are decisions the match stops on.
#[derive(Debug)]
struct Recorder {
    side: usize,
    /// The seat's policy decides once per ball (rows are balls: its family's [`Decision`]).
    per_ball: bool,
    /// A per-ball decision whose ball is not decided yet.
    open: Option<OpenBall>,
    obs_dim: usize,
    act_dim: usize,
    log_std: Vec<f32>,
    /// Most steps per chunk; a chunk is cut at the first rally end after half as many.
    chunk_steps: usize,
    template: v1::TrajectoryChunk,
    chunk: v1::TrajectoryChunk,
    /// A full chunk cut mid-rally, waiting for the next step's value to bootstrap with.
    pending: Option<v1::TrajectoryChunk>,
    chunks: Vec<v1::TrajectoryChunk>,
    scratch: Vec<f32>,
}

/// A strike-residual decision waiting for its ball's outcome.
#[derive(Debug)]
struct OpenBall {
    step: player::learned::PolicyStep,
    /// The signals of the steps since the decision, folded.
    signals: StepSignals,
    /// The point signals of those steps, summed.
    reward: f32,
}

impl Recorder {
    fn new(
        match_id: &str,
        side: usize,
        s: &v1::MatchSide,
        seat: &Seat,
        n_joints: usize,
        chunk_steps: usize,
    ) -> Self {
        let (obs_dim, act_dim, log_std) = match seat.policy() {
            Some(p) => (p.spec().obs_dim, p.spec().act_dim, p.log_std()),
            None => (arena::Observation::flat_len(n_joints), n_joints + 3, vec![]),
        };
        let template = v1::TrajectoryChunk {
            match_id: match_id.to_string(),
            player_id: s.player_id.clone(),
            version: s.version,
            obs_dim: obs_dim as u32,
            act_dim: act_dim as u32,
            log_std: log_std.clone(),
            signals_dim: SIGNALS_DIM as u32,
            ..Default::default()
        };
        Self {
            side,
            per_ball: seat
                .policy()
                .is_some_and(|p| p.spec().decision() == Decision::PerBall),
            open: None,
            obs_dim,
            act_dim,
            log_std,
            chunk_steps: chunk_steps.max(2),
            chunk: template.clone(),
            template,
            pending: None,
            chunks: vec![],
            scratch: vec![0.0; obs_dim],
        }
    }

    fn record(
        &mut self,
        obs: &arena::Observation,
        act: &arena::Action,
        seat: &Seat,
        signals: &StepSignals,
        reward: f32,
    ) {
        if self.per_ball {
            self.record_ball(seat, signals, reward);
            return;
        }
        match seat.policy() {
            Some(p) => {
                // A step the policy did not drive (a non-finite input) is left out.
                let Some(st) = p.last_step() else { return };
                if let Some(mut prev) = self.pending.take() {
                    prev.bootstrap_value = Some(st.value);
                    self.chunks.push(prev);
                }
                self.push_policy_step(st);
            }
            None => {
                let c = &mut self.chunk;
                obs.write_flat(&mut self.scratch);
                c.observations.extend_from_slice(&self.scratch);
                c.actions.extend_from_slice(&act.joint_targets);
                c.actions.extend_from_slice(&act.base_target);
                c.log_probs.push(0.0);
                c.values.push(0.0);
            }
        }
        self.end_row(reward, signals.rally_end, signals);
    }

    /// A strike-residual seat's step: opens a ball on a decision, folds the step into the
    /// open ball, and sends the ball as a row once it is decided.
    fn record_ball(&mut self, seat: &Seat, signals: &StepSignals, reward: f32) {
        if let Some(st) = seat.policy().and_then(PolicyPlayer::last_step) {
            // A decision while a ball is open: that ball was never decided (cannot happen
            // while the policy decides once per ball struck toward it); it is left out.
            debug_assert!(self.open.is_none(), "a decision while a ball is open");
            self.open = Some(OpenBall {
                step: st.clone(),
                signals: *signals,
                reward,
            });
        } else if let Some(o) = &mut self.open {
            o.signals.fold(signals);
            o.reward += reward;
        }
        let decided = self
            .open
            .as_ref()
            .is_some_and(|o| o.signals.valid_return || o.signals.rally_end);
        if !decided {
            return;
        }
        let Some(o) = self.open.take() else { return };
        // A rally that ended without a point (a let) is replayed: its ball decides nothing.
        let let_ended = o.signals.rally_end && !o.signals.valid_return && o.reward == 0.0;
        if let_ended {
            return;
        }
        self.push_policy_step(&o.step);
        self.end_row(o.reward, true, &o.signals);
    }

    /// Appends a policy's step (input, action, mean, log-probability, value) to the chunk.
    fn push_policy_step(&mut self, st: &player::learned::PolicyStep) {
        let c = &mut self.chunk;
        c.observations.extend_from_slice(&st.obs);
        c.actions.extend_from_slice(&st.action);
        c.means.extend_from_slice(&st.mean);
        c.log_probs.push(st.log_prob);
        c.values.push(st.value);
    }

    /// Ends a row with its reward, episode end and signals, and flushes the chunk when full:
    /// with the default size, at [`TRAJECTORY_CHUNK_STEPS`], or at an episode end from
    /// [`TRAJECTORY_CHUNK_STEPS_MIN`] on.
    fn end_row(&mut self, reward: f32, done: bool, signals: &StepSignals) {
        let c = &mut self.chunk;
        c.rewards.push(reward);
        c.dones.push(done);
        c.signals.extend_from_slice(&signals.to_row());
        let n = c.log_probs.len();
        if n >= self.chunk_steps || (n >= self.chunk_steps / 2 && done) {
            self.flush();
        }
    }

    fn flush(&mut self) {
        if self.chunk.log_probs.is_empty() {
            return;
        }
        debug_assert_eq!(
            self.chunk.observations.len(),
            self.chunk.log_probs.len() * self.obs_dim
        );
        debug_assert_eq!(
            self.chunk.actions.len(),
            self.chunk.log_probs.len() * self.act_dim
        );
        debug_assert!(self.log_std.is_empty() || self.log_std.len() == self.act_dim);
        if let Some(prev) = self.pending.take() {
            self.chunks.push(prev);
        }
        let full = std::mem::replace(&mut self.chunk, self.template.clone());
        if full.dones.last() == Some(&false) && !self.log_std.is_empty() {
            // Cut mid-rally: the next step's value bootstraps it.
            self.pending = Some(full);
        } else {
            self.chunks.push(full);
        }
    }

    /// Flushes the last chunk and any chunk still waiting for a bootstrap value (the match
    /// stopped after it).
    fn finish(&mut self) {
        self.flush();
        if let Some(prev) = self.pending.take() {
            self.chunks.push(prev);
        }
    }
}

/// The arena config a leased spec carries, checked against its hash.
pub fn config_of(spec: &v1::MatchSpec) -> Result<ArenaConfig, PlayError> {
    let cfg = if spec.arena_config_toml.trim().is_empty() {
        ArenaConfig::default()
    } else {
        ArenaConfig::from_toml(&spec.arena_config_toml)?
    };
    if !spec.config_hash.is_empty() && spec.config_hash != cfg.hash() {
        return Err(PlayError::Spec(format!(
            "config hash {} does not match the config's {}",
            spec.config_hash,
            cfg.hash()
        )));
    }
    Ok(cfg)
}

/// Plays a leased match to its end.
pub fn play_match(spec: &v1::MatchSpec) -> Result<MatchOutcome, PlayError> {
    play_match_recorded(spec).map(|(o, _)| o)
}

/// Plays a leased match to its end, recording the trajectories of the sides whose players
/// `spec.trajectory_player_ids` names.
pub fn play_match_recorded(
    spec: &v1::MatchSpec,
) -> Result<(MatchOutcome, Vec<v1::TrajectoryChunk>), PlayError> {
    play_match_recorded_in(
        spec,
        &checkpoints::CheckpointCache::new(checkpoints::CheckpointCache::default_dir()),
    )
}

/// [`play_match_recorded`] with policies from `cache`.
pub fn play_match_recorded_in(
    spec: &v1::MatchSpec,
    cache: &checkpoints::CheckpointCache,
) -> Result<(MatchOutcome, Vec<v1::TrajectoryChunk>), PlayError> {
    play_match_served(spec, cache, &PolicyNets::new())
}

/// Batched servers of the policies a worker's arenas play, by checkpoint SHA-256.
pub type PolicyNets = std::collections::HashMap<String, BatchedNet>;

/// One batched server per distinct policy the `specs` play whose checkpoint `cache` holds
/// (a checkpoint that does not load is left out: its matches fail as they would unbatched).
pub fn policy_nets(specs: &[v1::MatchSpec], cache: &checkpoints::CheckpointCache) -> PolicyNets {
    let mut nets = PolicyNets::new();
    for side in specs.iter().flat_map(|m| &m.sides) {
        if let Some(Kind::Policy(p)) = side.kind.as_ref().and_then(|k| k.kind.as_ref())
            && !nets.contains_key(&p.checkpoint_sha256)
            && let Ok(PlayerSpec::Policy(r)) = player_spec_in(side.kind.as_ref(), cache)
            && let Some(ckpt) = r.loaded
            && let Ok(net) = BatchedNet::spawn(ckpt)
        {
            nets.insert(p.checkpoint_sha256.clone(), net);
        }
    }
    nets
}

/// [`play_match_recorded_in`] with the forward passes of policies `nets` serves batched
/// across every match that uses them (the result is the same bit for bit).
pub fn play_match_served(
    spec: &v1::MatchSpec,
    cache: &checkpoints::CheckpointCache,
    nets: &PolicyNets,
) -> Result<(MatchOutcome, Vec<v1::TrajectoryChunk>), PlayError> {
    play_match_chunked(spec, cache, nets, TRAJECTORY_CHUNK_STEPS, None)
}

/// Called after every control step of a match with the arena and that step's events (what
/// [`replay::track`] records).
pub type StepObserver<'a> = &'a mut dyn FnMut(&Arena, &[arena::Event]);

/// [`play_match_served`] with trajectory chunks of at most `chunk_steps` steps, and an
/// observer of every step.
fn play_match_chunked(
    spec: &v1::MatchSpec,
    cache: &checkpoints::CheckpointCache,
    nets: &PolicyNets,
    chunk_steps: usize,
    mut observe: Option<StepObserver<'_>>,
) -> Result<(MatchOutcome, Vec<v1::TrajectoryChunk>), PlayError> {
    let cfg = config_of(spec)?;
    if spec.sides.len() != 2 {
        return Err(PlayError::Spec(format!(
            "{} sides, expected 2",
            spec.sides.len()
        )));
    }
    let mut arena = Arena::new(cfg.clone(), spec.seed)?;
    let robot = arena.robot().clone();
    let mut players = seats(spec, cache, nets, &robot, &cfg)?;
    let mut recorders: Vec<Recorder> = (0..2)
        .filter(|&i| recorded(spec, i))
        .map(|i| {
            Recorder::new(
                &spec.match_id,
                i,
                &spec.sides[i],
                &players[i],
                robot.num_joints(),
                chunk_steps,
            )
        })
        .collect();
    let probe = SignalProbe::new(&robot, &cfg);
    let mut tally = EventTally::default();
    while !arena.output().done {
        if arena.time_s() > MATCH_SIM_S_MAX {
            return Err(PlayError::TooLong(MATCH_SIM_S_MAX));
        }
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        let obs = if recorders.is_empty() {
            None
        } else {
            Some([o.obs[0].clone(), o.obs[1].clone()])
        };
        let out = arena.step(&a)?;
        let observed = observe.is_some().then(|| out.events.clone());
        let point = tally.add(out);
        if let Some(obs) = obs {
            for rec in &mut recorders {
                let k = rec.side;
                let reward = match point {
                    Some(w) if w == k => 1.0,
                    Some(_) => -1.0,
                    None => 0.0,
                };
                let signals = probe.signals(out, k, &a[k]);
                rec.record(&obs[k], &a[k], &players[k], &signals, reward);
            }
        }
        if let (Some(f), Some(events)) = (observe.as_mut(), observed) {
            f(&arena, &events);
        }
    }
    let mut chunks = Vec::new();
    for mut rec in recorders {
        rec.finish();
        chunks.append(&mut rec.chunks);
    }
    let score = arena.output().score;
    let winner = match score.winner {
        Some(arena::Side::A) => 0,
        Some(arena::Side::B) => 1,
        None => return Err(PlayError::Spec("the match ended without a winner".into())),
    };
    let outcome = MatchOutcome {
        score: score.total_points,
        winner,
        events: tally.summary(),
        sim_duration_s: arena.time_s(),
        arena_version: arena::ARENA_VERSION.into(),
        config_hash: cfg.hash(),
    };
    Ok((outcome, chunks))
}

/// Whether side `i`'s trajectories go to a learner.
fn recorded(spec: &v1::MatchSpec, i: usize) -> bool {
    spec.trajectory_player_ids
        .contains(&spec.sides[i].player_id)
}

/// Both sides' players: a policy is served by the worker's batched network when it has one,
/// and explores (its noise seeded apart) on a side whose trajectories go to a learner.
fn seats(
    spec: &v1::MatchSpec,
    cache: &checkpoints::CheckpointCache,
    nets: &PolicyNets,
    robot: &arena::robot::RobotModel,
    cfg: &ArenaConfig,
) -> Result<[Seat; 2], PlayError> {
    let build = |i: usize| -> Result<Seat, PlayError> {
        let seed = spec.seed.wrapping_mul(2) + i as u64;
        let ps = player_spec_in(spec.sides[i].kind.as_ref(), cache)?;
        let err = |e: PlayerError| PlayError::Spec(e.to_string());
        if let PlayerSpec::Policy(p) = &ps {
            let mut player = p.player(robot, cfg, seed).map_err(err)?;
            if let Some(net) = nets.get(&p.sha256) {
                player = player.served_by(net.clone());
            }
            if !recorded(spec, i) {
                return Ok(Seat::Other(Box::new(player)));
            }
            // A learner's side of a training match explores; its noise has its own seed.
            let player = player.exploring(seed ^ EXPLORATION_SEED_SALT);
            return Ok(Seat::Learning(Box::new(player)));
        }
        Ok(Seat::Other(ps.build(robot, cfg, seed).map_err(err)?))
    };
    Ok([build(0)?, build(1)?])
}

/// The match's events as its summary counts them: rallies, lets, contacts and valid returns
/// per side, and the SHA-256 of every event's JSON in order.
#[derive(Default)]
struct EventTally {
    hasher: Sha256,
    rallies: u32,
    lets: u32,
    contacts: [u32; 2],
    valid: [u32; 2],
    falls: [u32; 2],
}

impl EventTally {
    /// Counts one step's events and rallies; returns the side that won a point in it.
    fn add(&mut self, out: &arena::StepOutput) -> Option<usize> {
        for e in &out.events {
            self.hasher
                .update(serde_json::to_string(e).unwrap_or_default().as_bytes());
            match e.kind {
                EventKind::Contact { player, .. } => self.contacts[player.index()] += 1,
                EventKind::ValidReturn { player } => self.valid[player.index()] += 1,
                EventKind::Fall { player } => self.falls[player.index()] += 1,
                _ => {}
            }
        }
        let mut point = None;
        for r in &out.rallies {
            self.rallies += 1;
            match r.result {
                RallyResult::Let { .. } => self.lets += 1,
                RallyResult::Point { winner, .. } => point = Some(winner.index()),
            }
        }
        point
    }

    /// The summary a result carries.
    fn summary(self) -> v1::EventsSummary {
        v1::EventsSummary {
            rallies: self.rallies,
            lets: self.lets,
            contacts: self.contacts.to_vec(),
            valid_returns: self.valid.to_vec(),
            events_sha256: player::learned::hex(&self.hasher.finalize()),
            falls: self.falls.to_vec(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arena::config::MatchFormat;

    fn kind(k: Kind) -> Option<v1::PlayerKind> {
        Some(v1::PlayerKind { kind: Some(k) })
    }

    fn spec(a: Kind, b: Kind, seed: u64) -> v1::MatchSpec {
        let mut cfg = ArenaConfig::default();
        cfg.rules.format = MatchFormat::FirstTo { points: 5 };
        v1::MatchSpec {
            match_id: "m".into(),
            sides: vec![
                v1::MatchSide {
                    player_id: "a".into(),
                    version: 1,
                    kind: kind(a),
                },
                v1::MatchSide {
                    player_id: "b".into(),
                    version: 1,
                    kind: kind(b),
                },
            ],
            seed,
            config_hash: cfg.hash(),
            arena_config_toml: toml_of(&cfg),
            ..Default::default()
        }
    }

    fn toml_of(cfg: &ArenaConfig) -> String {
        toml::to_string(cfg).unwrap()
    }

    #[test]
    fn planner_beats_idle_and_replays_identically() {
        let s = spec(
            Kind::Planner(v1::PlannerParams {
                skill_noise: 0.0,
                ..Default::default()
            }),
            Kind::Idle(v1::Empty {}),
            4,
        );
        let first = play_match(&s).unwrap();
        assert_eq!(first.winner, 0, "{first:?}");
        assert_eq!(first.score[0], 5);
        let again = play_match(&s).unwrap();
        assert_eq!(first, again, "same spec, same events hash");
        // The viewer's track is the same match: its hash and score, a frame every 40 ms of
        // simulated time and at each point's end, a position per link and side in each frame, a score per point.
        let t =
            replay::track(&s, &checkpoints::CheckpointCache::new(std::env::temp_dir())).unwrap();
        assert_eq!(
            (t.events_sha256.as_str(), t.score),
            (first.events.events_sha256.as_str(), first.score)
        );
        let frames = t.t_s.len();
        let points = f64::from(first.score[0] + first.score[1]);
        let expected = first.sim_duration_s / t.frame_dt_s;
        assert!(
            frames as f64 >= expected - 2.0 && frames as f64 <= expected + 2.0 + points,
            "{frames} frames, {expected} + up to {points}"
        );
        assert_eq!(
            *t.t_s.last().unwrap(),
            first.sim_duration_s,
            "the last frame ends the match"
        );
        assert!((t.frame_dt_s - 1.0 / replay::TRACK_FPS).abs() < 1e-9);
        let links = t.link_names.len();
        assert!(links > 10 && t.parents.len() == links);
        assert_eq!(
            t.parents.iter().filter(|p| p.is_none()).count(),
            1,
            "one root"
        );
        assert_eq!(
            (t.ball_mm.len(), t.a_mm.len(), t.b_mm.len()),
            (3 * frames, 3 * links * frames, 3 * links * frames)
        );
        assert!(t.t_s.windows(2).all(|w| w[1] > w[0]));
        assert_eq!(t.scores.last().unwrap().1, first.score);
        assert_eq!(t.scores.len() as u32, 1 + first.score[0] + first.score[1]);
        assert!(!t.truncated);
        // Side A stands at -x, side B at +x (mm), the ball starts above the table.
        assert!(
            t.a_mm[0] < 0 && t.b_mm[0] > 0,
            "{} {}",
            t.a_mm[0],
            t.b_mm[0]
        );
        let json = serde_json::to_string(&t).unwrap();
        // About 1 kB per frame of two 32-link humanoids at millimetres.
        assert!(
            json.len() < 1_200 * frames + 10_000,
            "{} bytes for {frames} frames",
            json.len()
        );
    }

    #[test]
    fn trajectories_are_recorded_for_the_sides_asked_for() {
        let mut s = spec(
            Kind::Planner(v1::PlannerParams {
                skill_noise: 0.0,
                ..Default::default()
            }),
            Kind::Idle(v1::Empty {}),
            6,
        );
        let (plain, none) = play_match_recorded(&s).unwrap();
        assert!(none.is_empty());
        s.trajectory_player_ids = vec!["b".into()];
        let (outcome, chunks) = play_match_recorded(&s).unwrap();
        assert_eq!(outcome, plain, "recording changes nothing in the match");
        assert!(chunks.iter().all(|c| c.player_id == "b" && c.version == 1));
        let steps: usize = chunks.iter().map(|c| c.log_probs.len()).sum();
        let c = &chunks[0];
        assert_eq!(c.observations.len(), c.log_probs.len() * c.obs_dim as usize);
        assert_eq!(c.actions.len(), c.log_probs.len() * c.act_dim as usize);
        // One done per rally end, and the point signal: B wins or loses every point.
        let dones: usize = chunks.iter().flat_map(|c| &c.dones).filter(|d| **d).count();
        let reward: f32 = chunks.iter().flat_map(|c| &c.rewards).sum();
        let [a, b] = outcome.score;
        assert_eq!(dones as u32, outcome.events.rallies);
        assert!(dones as u32 >= a + b);
        assert_eq!(reward, b as f32 - a as f32);
        assert!(steps > dones);
    }

    #[test]
    fn a_learning_policy_side_explores_and_records_what_it_did() {
        use player::learned::{Checkpoint, PolicySpec};
        let dir = tempfile::tempdir().unwrap();
        let cache = checkpoints::CheckpointCache::new(dir.path());
        let n = arena::robot::RobotModel::load("g1").unwrap().num_joints();
        let pspec = PolicySpec::hierarchical("g1", n, vec![16, 16]);
        let ckpt = Checkpoint::init(pspec.clone(), &burn::prelude::Device::default());
        let sha = cache.put(&ckpt.to_bytes().unwrap()).unwrap();
        let policy = Kind::Policy(v1::PolicyParams {
            checkpoint_sha256: sha,
        });
        let mut s = spec(policy, Kind::Idle(v1::Empty {}), 3);
        s.trajectory_player_ids = vec!["a".into()];
        let (outcome, chunks) = play_match_recorded_in(&s, &cache).unwrap();
        assert!(!chunks.is_empty());
        let (od, ad) = (pspec.obs_dim, pspec.act_dim);
        for c in &chunks {
            let steps = c.log_probs.len();
            assert_eq!((c.obs_dim as usize, c.act_dim as usize), (od, ad));
            assert_eq!(c.observations.len(), steps * od);
            assert_eq!((c.actions.len(), c.means.len()), (steps * ad, steps * ad));
            assert_eq!(c.log_std.len(), ad);
            assert_eq!(c.signals.len(), steps * SIGNALS_DIM);
            assert_eq!(c.dones.last(), Some(&true), "a chunk ends with a rally end");
            // Sampled, not the mean: the actions differ from the means and have log-densities.
            assert!(c.actions.iter().zip(&c.means).any(|(a, m)| a != m));
            assert!(c.log_probs.iter().all(|l| l.is_finite() && *l != 0.0));
            let rows: Vec<StepSignals> = c
                .signals
                .chunks(SIGNALS_DIM)
                .map(|r| StepSignals::from_row(r).unwrap())
                .collect();
            assert!(rows.iter().zip(&c.dones).all(|(r, d)| r.rally_end == *d));
        }
        let received: usize = chunks
            .iter()
            .flat_map(|c| c.signals.chunks(SIGNALS_DIM))
            .filter(|r| StepSignals::from_row(r).unwrap().received)
            .count();
        assert!(received > 0, "the policy received serves");
        // The exploration noise is seeded by the match: a replay records the same steps, and so
        // does a replay whose forward passes are batched with another match's.
        let (again, chunks2) = play_match_recorded_in(&s, &cache).unwrap();
        assert_eq!((&outcome, &chunks), (&again, &chunks2));
        // Chunks cut mid-rally carry the value of the observation after them: the next
        // chunk's first value. Chunks that end a rally carry none.
        let (_, short) = play_match_chunked(&s, &cache, &PolicyNets::new(), 40, None).unwrap();
        let cut = short
            .windows(2)
            .filter(|w| w[0].dones.last() == Some(&false));
        let mut n_cut = 0;
        for w in cut {
            assert_eq!(w[0].bootstrap_value, Some(w[1].values[0]));
            n_cut += 1;
        }
        assert!(n_cut > 0, "some chunks were cut mid-rally");
        assert!(
            short
                .iter()
                .filter(|c| c.dones.last() == Some(&true))
                .all(|c| c.bootstrap_value.is_none())
        );
        let steps = |c: &[v1::TrajectoryChunk]| c.iter().map(|c| c.log_probs.len()).sum::<usize>();
        assert_eq!(steps(&short), steps(&chunks), "the same steps, cut finer");
        let mut other = s.clone();
        other.seed = 4;
        let nets = policy_nets(&[s.clone(), other.clone()], &cache);
        assert_eq!(nets.len(), 1);
        let (served, both) = std::thread::scope(|t| {
            let a = t.spawn(|| play_match_served(&s, &cache, &nets).unwrap());
            let b = t.spawn(|| play_match_served(&other, &cache, &nets).unwrap());
            (a.join().unwrap(), b.join().unwrap())
        });
        assert_eq!(served, (outcome, chunks));
        assert_eq!(both, play_match_recorded_in(&other, &cache).unwrap());
        let (batches, rows) = nets.values().next().unwrap().stats();
        assert!(rows > 0 && batches <= rows);
    }

    #[test]
    fn a_strike_residual_side_records_one_row_per_decided_ball() {
        use player::learned::{Checkpoint, PolicySpec};
        let dir = tempfile::tempdir().unwrap();
        let cache = checkpoints::CheckpointCache::new(dir.path());
        let pspec = PolicySpec::strike_residual("g1", vec![16, 16]);
        let ckpt = Checkpoint::init(pspec.clone(), &burn::prelude::Device::default());
        let sha = cache.put(&ckpt.to_bytes().unwrap()).unwrap();
        let policy = Kind::Policy(v1::PolicyParams {
            checkpoint_sha256: sha,
        });
        let planner = Kind::Planner(v1::PlannerParams::default());
        let mut s = spec(policy, planner, 5);
        s.trajectory_player_ids = vec!["a".into()];
        let (outcome, chunks) = play_match_recorded_in(&s, &cache).unwrap();
        let (od, ad) = (pspec.obs_dim, pspec.act_dim);
        let mut rows = 0;
        let mut valid = 0;
        for c in &chunks {
            let n = c.log_probs.len();
            assert_eq!((c.observations.len(), c.actions.len()), (n * od, n * ad));
            assert!(c.dones.iter().all(|d| *d), "every ball is its own episode");
            assert!(c.bootstrap_value.is_none());
            for (r, reward) in c.signals.chunks(SIGNALS_DIM).zip(&c.rewards) {
                let r = StepSignals::from_row(r).unwrap();
                // A ball is decided by this side's valid return or by a point.
                assert!(r.valid_return || (r.rally_end && *reward != 0.0), "{r:?}");
                valid += usize::from(r.valid_return);
            }
            rows += n;
        }
        // One decision per ball at most: far fewer rows than control steps, and no more
        // valid balls than the referee's valid returns of side a.
        let steps = (outcome.sim_duration_s / 0.02) as usize;
        assert!(
            rows > 0 && rows * 20 < steps,
            "{rows} rows in {steps} steps"
        );
        assert!(valid > 0 && valid <= outcome.events.valid_returns[0] as usize);
        let (_, again) = play_match_recorded_in(&s, &cache).unwrap();
        assert_eq!(chunks, again);
    }

    #[test]
    fn bad_specs_are_errors() {
        let mut s = spec(Kind::Idle(v1::Empty {}), Kind::Idle(v1::Empty {}), 1);
        s.config_hash = "deadbeef".into();
        assert!(matches!(play_match(&s), Err(PlayError::Spec(_))));
        let mut s = spec(Kind::Idle(v1::Empty {}), Kind::Idle(v1::Empty {}), 1);
        s.sides.pop();
        assert!(matches!(play_match(&s), Err(PlayError::Spec(_))));
        let mut s = spec(Kind::Idle(v1::Empty {}), Kind::Idle(v1::Empty {}), 1);
        s.arena_config_toml = "[physics]\ndt_s = -1.0".into();
        s.config_hash.clear();
        assert!(matches!(play_match(&s), Err(PlayError::Arena(_))));
    }
}
