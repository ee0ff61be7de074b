//! Calibration: fits the planner's constants from recorded arena trajectories by least squares,
//! as HITTER fitted its constants from motion-capture data.
//!
//! - drag from serve flights before their first bounce (spinless), by 1-D least squares on the
//!   position residuals of the planner's flight model;
//! - table restitution and friction from the velocities just before and after each bounce;
//! - Magnus from flights after a bounce, with the spin the (fitted) bounce model predicts;
//! - paddle restitution and tangential retention from the relative velocities before and after
//!   each paddle contact (closed-form least squares);
//! - the striker's aim correction ([`AimCorrection`]) from each shot's commanded and true
//!   outgoing velocity (medians of the direction and speed errors).

use arena::Controller;
use arena::ball::{BounceModel, FlightModel, V3};
use arena::config::ArenaConfig;
use arena::obs::TruthSample;
use arena::{Arena, EventKind};
use serde::Serialize;

use crate::model::BallModelConfig;
use crate::plan::{AimCorrection, spin_slip};
use crate::striker::{PlannerConfig, Striker};

/// What started a free flight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Origin {
    /// The serve machine's launch (spinless under the default serve distribution).
    Serve,
    /// A table bounce, with the velocity and spin just before it.
    Bounce(V3, V3),
    /// Anything else (a paddle or the net: spin the planner cannot know).
    Other,
}

/// Recorded trajectories.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Free flights (ground-truth samples at every physics step) and what started each.
    pub flights: Vec<(Vec<TruthSample>, Origin)>,
    /// Bounces: (velocity, spin) before and velocity after.
    pub bounces: Vec<(V3, V3, V3)>,
    /// Paddle contacts.
    pub contacts: Vec<PaddleContact>,
    /// Shots: the outgoing velocity the striker planned its racket for and the true one
    /// [`SHOT_SETTLE_STEPS`] physics steps after the contact, in the hitter's own frame.
    pub shots: Vec<(V3, V3)>,
}

/// One paddle contact as the physics resolved it (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaddleContact {
    /// Ball velocity on the step before the contact.
    pub vel_in: V3,
    /// Ball spin then.
    pub spin_in: V3,
    /// Ball velocity on the contact's step.
    pub vel_out: V3,
    /// Blade normal.
    pub normal: V3,
    /// Blade velocity.
    pub blade_vel: V3,
}

/// Physics steps after a contact at which a shot's true outgoing velocity is read (the contact
/// is resolved by then).
pub const SHOT_SETTLE_STEPS: u64 = 2;

/// Plays matches of the planner `pc` against itself for `sim_s` simulated seconds and records
/// the truth.
pub fn record(
    cfg: &ArenaConfig,
    pc: &PlannerConfig,
    seed: u64,
    sim_s: f64,
) -> Result<Recording, arena::ArenaError> {
    let mut arena = Arena::new(cfg.clone(), seed)?;
    let robot = arena.robot().clone();
    let pc = pc.clone();
    let mut players = [
        Striker::new(pc.clone(), &robot, cfg, seed),
        Striker::new(pc, &robot, cfg, seed + 1),
    ];
    let mut t = Truths {
        // Each player's frame is fixed by its anchor (resets keep it).
        frames: [0, 1].map(|i| arena.world.humanoids[i].frame),
        rec: Recording::default(),
        pending_shot: None,
        prev: None,
        flight: Vec::new(),
        origin: Origin::Other,
    };
    let mut done_s = 0.0;
    while done_s + arena.time_s() < sim_s {
        let o = arena.output();
        let a = [
            players[0].act(&o.obs[0], &o.mocap[0]),
            players[1].act(&o.obs[1], &o.mocap[1]),
        ];
        let out = match arena.step(&a) {
            Ok(out) => out,
            Err(_) => {
                // The match is over: start the next one.
                done_s += arena.time_s();
                arena.reset(seed + 1 + done_s as u64)?;
                continue;
            }
        };
        for s in &out.truth {
            t.sample(s, &out.events, &players);
        }
    }
    Ok(t.rec)
}

/// The recorder of [`record`]: free flights between touches, bounces, paddle contacts and
/// each shot's commanded and true outgoing velocity.
struct Truths {
    frames: [arena::rapier3d::math::Pose; 2],
    rec: Recording,
    /// A shot waiting for its true outgoing velocity: (player, commanded velocity, contact step).
    pending_shot: Option<(usize, V3, u64)>,
    prev: Option<TruthSample>,
    flight: Vec<TruthSample>,
    origin: Origin,
}

impl Truths {
    /// Records one physics step's true state with that step's events.
    fn sample(&mut self, s: &TruthSample, events: &[arena::Event], players: &[Striker; 2]) {
        if let Some((i, cmd, step)) = self.pending_shot
            && s.step >= step + SHOT_SETTLE_STEPS
        {
            self.pending_shot = None;
            if !s.parked {
                let v = s.ball[1];
                let q = self.frames[i].rotation.inverse()
                    * arena::rapier3d::math::Vector::new(v[0] as f32, v[1] as f32, v[2] as f32);
                self.rec
                    .shots
                    .push((cmd, [q.x as f64, q.y as f64, q.z as f64]));
            }
        }
        let touched: Vec<&EventKind> = events
            .iter()
            .filter(|e| e.step == s.step)
            .map(|e| &e.kind)
            .collect();
        let broke = s.parked
            || touched.iter().any(|k| {
                matches!(
                    k,
                    EventKind::Bounce { .. }
                        | EventKind::Contact { .. }
                        | EventKind::Net
                        | EventKind::Floor
                        | EventKind::BodyHit { .. }
                        | EventKind::Serve { .. }
                )
            });
        if broke {
            self.touch(s, &touched, players);
        } else if !s.parked {
            self.flight.push(*s);
        }
        self.prev = Some(*s);
    }

    /// A touch ends the current flight: keeps it if long enough, records a bounce or a paddle
    /// contact (and the shot it starts), and starts the next flight.
    fn touch(&mut self, s: &TruthSample, touched: &[&EventKind], players: &[Striker; 2]) {
        if self.flight.len() >= MIN_FLIGHT_SAMPLES {
            self.rec
                .flights
                .push((std::mem::take(&mut self.flight), self.origin));
        }
        self.flight.clear();
        self.origin = if touched.iter().any(|k| matches!(k, EventKind::Serve { .. })) {
            Origin::Serve
        } else {
            Origin::Other
        };
        if let Some(p) = self.prev.filter(|p| !p.parked && !s.parked) {
            for k in touched {
                match k {
                    EventKind::Bounce { .. } => {
                        self.rec.bounces.push((p.ball[1], p.ball[2], s.ball[1]));
                        self.origin = Origin::Bounce(p.ball[1], p.ball[2]);
                    }
                    EventKind::Contact { player, .. } => {
                        if let Some(plan) = players[player.index()].plan() {
                            self.pending_shot = Some((player.index(), plan.ball_vel_cmd, s.step));
                        }
                        let pd = p.paddle[player.index()];
                        let f = |v: [f32; 3]| [v[0] as f64, v[1] as f64, v[2] as f64];
                        self.rec.contacts.push(PaddleContact {
                            vel_in: p.ball[1],
                            spin_in: p.ball[2],
                            vel_out: s.ball[1],
                            normal: f(pd[1]),
                            blade_vel: f(pd[2]),
                        });
                    }
                    _ => {}
                }
            }
        }
        if !s.parked
            && touched
                .iter()
                .any(|k| matches!(k, EventKind::Bounce { .. }))
        {
            self.flight.push(*s); // the flight after a bounce starts at the bounce
        }
    }
}

/// Shortest free flight used for fitting (physics steps).
pub const MIN_FLIGHT_SAMPLES: usize = 40;

fn golden(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> f64 {
    let (mut a, mut b) = (lo, hi);
    let g = 0.618_033_988_75;
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

fn flight_residual(samples: &[TruthSample], flight: &FlightModel, spin: V3) -> f64 {
    let (mut p, mut v) = (samples[0].ball[0], samples[0].ball[1]);
    let mut err = 0.0;
    for w in samples.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        (p, v) = flight.rk4(p, v, spin, dt);
        let q = w[1].ball[0];
        err += (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
    }
    err
}

/// Fitted constants and their fit quality.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// The fitted model (fields not fitted keep the starting values).
    pub model: BallModelConfig,
    /// Flights, bounces and contacts used.
    pub flights: usize,
    /// Bounces used.
    pub bounces: usize,
    /// Paddle contacts used.
    pub contacts: usize,
    /// RMS position residual of the fitted flight model over the spinless flights (m).
    pub flight_rms_m: f64,
    /// The striker's aim correction (None without recorded shots).
    pub aim: Option<AimCorrection>,
    /// Shots behind it.
    pub shots: usize,
}

/// Fits the constants, starting from `start` (brackets are +-60 % around it): drag from the
/// serves' spinless flights, the table bounce, Magnus from the flights after a bounce, and the
/// paddle's restitution and tangential retention from the contacts.
pub fn fit(rec: &Recording, start: &BallModelConfig) -> Calibration {
    let mut m = start.clone();
    let flight_rms_m = fit_drag(rec, start, &mut m);
    fit_bounce(rec, start, &mut m);
    fit_magnus(rec, start, &mut m);
    fit_paddle(rec, &mut m);
    Calibration {
        model: m,
        flights: rec.flights.len(),
        bounces: rec.bounces.len(),
        contacts: rec.contacts.len(),
        flight_rms_m,
        aim: AimCorrection::fit(&rec.shots),
        shots: rec.shots.len(),
    }
}

/// The flight model of `m`'s gravity with drag `kd` and Magnus `km`.
fn flight(m: &BallModelConfig, kd: f64, km: f64) -> FlightModel {
    FlightModel {
        gravity_mps2: m.gravity_mps2,
        drag_per_m: kd,
        magnus: km,
    }
}

/// Fits the drag to the serves' flights (no spin); their RMS position residual (m).
fn fit_drag(rec: &Recording, start: &BallModelConfig, m: &mut BallModelConfig) -> f64 {
    let spinless: Vec<&[TruthSample]> = rec
        .flights
        .iter()
        .filter(|(_, o)| *o == Origin::Serve)
        .map(|(f, _)| f.as_slice())
        .collect();
    let n_pts: usize = spinless.iter().map(|f| f.len() - 1).sum();
    let residual = |m: &BallModelConfig, kd: f64| -> f64 {
        spinless
            .iter()
            .map(|f| flight_residual(f, &flight(m, kd, 0.0), [0.0; 3]))
            .sum()
    };
    if !spinless.is_empty() {
        let mc = m.clone();
        m.drag_per_m = golden(
            0.4 * start.drag_per_m,
            1.6 * start.drag_per_m + 1e-3,
            |kd| residual(&mc, kd),
        );
    }
    if n_pts > 0 {
        (residual(m, m.drag_per_m) / n_pts as f64).sqrt()
    } else {
        0.0
    }
}

/// Fits the table bounce's restitution and friction, alternating three times.
fn fit_bounce(rec: &Recording, start: &BallModelConfig, m: &mut BallModelConfig) {
    if rec.bounces.is_empty() {
        return;
    }
    let radius_m = m.ball_radius_m;
    let err = |cv: f64, mu: f64| -> f64 {
        let b = BounceModel {
            restitution: cv,
            friction: mu,
            radius_m,
        };
        rec.bounces
            .iter()
            .map(|(v0, w0, v1)| {
                let (v, _) = b.apply(*v0, *w0);
                (v[0] - v1[0]).powi(2) + (v[1] - v1[1]).powi(2) + (v[2] - v1[2]).powi(2)
            })
            .sum()
    };
    for _ in 0..3 {
        let mu = m.bounce_friction;
        m.bounce_restitution = golden(0.4 * start.bounce_restitution, 1.0, |cv| err(cv, mu));
        let cv = m.bounce_restitution;
        m.bounce_friction = golden(0.0, 1.6 * start.bounce_friction + 0.05, |mu| err(cv, mu));
    }
}

/// Fits Magnus to the flights after a bounce, their spin from the fitted bounce model.
fn fit_magnus(rec: &Recording, start: &BallModelConfig, m: &mut BallModelConfig) {
    let bounce = BounceModel {
        restitution: m.bounce_restitution,
        friction: m.bounce_friction,
        radius_m: m.ball_radius_m,
    };
    let spun: Vec<(&[TruthSample], V3)> = rec
        .flights
        .iter()
        .filter_map(|(f, o)| match *o {
            Origin::Bounce(v0, w0) => Some((f.as_slice(), bounce.apply(v0, w0).1)),
            _ => None,
        })
        .collect();
    if !spun.is_empty() {
        let (kd, mc) = (m.drag_per_m, m.clone());
        m.magnus = golden(0.0, 1.6 * start.magnus + 0.002, |km| {
            spun.iter()
                .map(|(f, w)| flight_residual(f, &flight(&mc, kd, km), *w))
                .sum()
        });
    }
}

/// Fits the paddle (the model of `plan::rebound`): the relative normal velocity reversed and
/// scaled by e; the relative tangential velocity loses 1 - k of the contact point's slip (the
/// centre's tangential velocity plus the spin's `w x (-r n)`).
fn fit_paddle(rec: &Recording, m: &mut BallModelConfig) {
    if rec.contacts.is_empty() {
        return;
    }
    let r = m.ball_radius_m;
    let (mut nn, mut nd, mut tn, mut td) = (0.0, 0.0, 0.0, 0.0);
    for c in &rec.contacts {
        let (vr, n, w) = (c.blade_vel, c.normal, c.spin_in);
        let ri = [0, 1, 2].map(|i| c.vel_in[i] - vr[i]);
        let ro = [0, 1, 2].map(|i| c.vel_out[i] - vr[i]);
        let d = |a: V3| a[0] * n[0] + a[1] * n[1] + a[2] * n[2];
        let (rin, ron) = (d(ri), d(ro));
        nn += -ron * rin;
        nd += rin * rin;
        let spin_t = spin_slip(w, n, r);
        let slip = [0, 1, 2].map(|i| ri[i] - rin * n[i] + spin_t[i]);
        let lost = [0, 1, 2].map(|i| (ro[i] - ron * n[i]) - (ri[i] - rin * n[i]));
        tn += -(lost[0] * slip[0] + lost[1] * slip[1] + lost[2] * slip[2]);
        td += slip[0] * slip[0] + slip[1] * slip[1] + slip[2] * slip[2];
    }
    if nd > 0.0 {
        m.paddle_restitution = (nn / nd).clamp(0.0, 1.0);
    }
    if td > 0.0 {
        m.paddle_tangential_retention = (1.0 - tn / td).clamp(0.0, 1.0);
    }
}
