//! Ball state estimation from timestamped motion-capture samples (own frame).
//!
//! - [`QuadFit`]: HITTER's estimator, a least-squares quadratic fit over the latest samples
//!   (31 at 360 Hz), cleared when a bounce or hit breaks the arc.
//! - [`Ekf`]: the default, an extended Kalman filter on (position, velocity, spin) whose process
//!   model is the planner's drag and Magnus flight plus table bounce, so it keeps its memory
//!   across a bounce. Spin is observed only through its Magnus curve and what a bounce does to
//!   it; with `spin_sigma_radps = 0` it is not estimated, only carried through bounces by the
//!   model from zero at each hit.
//!
//! Both allocate nothing after construction and reject non-finite samples.

use arena::ball::V3;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::model::{BallModel, TableGeometry};

/// A ball state estimate at a sample time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallEstimate {
    /// Time of the estimate (the latest sample's capture time, s).
    pub t_s: f64,
    /// Position (m).
    pub pos: V3,
    /// Velocity (m/s).
    pub vel: V3,
    /// Acceleration (m/s^2): fitted (QuadFit) or from the model (Ekf).
    pub acc: V3,
    /// Spin (rad/s): the EKF's estimate (from the Magnus curve and the bounces seen, starting
    /// from zero at a hit), or, without spin estimation, what the planner's bounce model
    /// predicts after the last table bounce seen (zero before any).
    pub spin: V3,
    /// Whether a table bounce was seen since the estimator was reset or the arc restarted
    /// after a hit.
    pub bounced: bool,
}

/// Something that turns samples into a ball state.
pub trait BallEstimator: Send {
    /// Forgets everything (a new rally).
    fn reset(&mut self);
    /// Adds one sample; non-finite samples are ignored.
    fn push(&mut self, t_s: f64, pos: [f32; 3]);
    /// The current estimate, if there is enough data.
    fn estimate(&self) -> Option<BallEstimate>;
}

/// Which estimator to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// HITTER's quadratic fit.
    QuadFit,
    /// The drag- and bounce-aware EKF (default).
    Ekf,
}

/// Estimator settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Which estimator.
    pub kind: EstimatorKind,
    /// QuadFit window (HITTER: the nearest 31 samples).
    pub window: usize,
    /// QuadFit: fewest samples for an estimate (a quadratic needs 3; 6 keeps noise bounded).
    pub min_samples: usize,
    /// A sample farther than this from the current fit's extrapolation breaks the arc
    /// (a bounce or a hit): 6 sigma of 2 mm noise plus model slack.
    pub break_gate_m: f64,
    /// Measurement noise assumed (m, per axis; the arena's default 2 mm).
    pub noise_sigma_m: f64,
    /// EKF process noise: white acceleration (m/s^2) absorbing model error. 0.3 by default:
    /// with spin in the state, a larger one takes the Magnus curve for noise (planner-bench,
    /// g1, 600 points: returns' topspin estimate correlates 0.64 with the truth at 0.5, 0.90 at
    /// 0.3, 0.95 at 0.15; mean rally 4.95, 4.99, 4.97; at 1.0 the spin hardly moves).
    pub accel_noise_mps2: f64,
    /// EKF: velocity uncertainty added at a predicted bounce (m/s).
    pub bounce_vel_sigma_mps: f64,
    /// EKF: prior spread of each spin component after a hit (rad/s); 0 turns spin estimation
    /// off (spin is then only carried through bounces by the model, from zero at each hit).
    /// Returns in the arena carry 20-60 rad/s (planner-bench, g1); 40 by default.
    pub spin_sigma_radps: f64,
    /// EKF: spin random walk (rad/s per sqrt(s)), for the spin decay the model omits.
    pub spin_noise_radps: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            kind: EstimatorKind::Ekf,
            window: 31,
            min_samples: 6,
            break_gate_m: 0.015,
            noise_sigma_m: 0.002,
            accel_noise_mps2: 0.3,
            bounce_vel_sigma_mps: 0.15,
            spin_sigma_radps: 40.0,
            spin_noise_radps: 1.0,
        }
    }
}

/// Most samples the quadratic fit can hold.
pub const WINDOW_MAX: usize = 128;

fn finite(p: [f32; 3], t: f64) -> bool {
    t.is_finite() && p.iter().all(|x| x.is_finite())
}

/// HITTER's least-squares quadratic fit.
#[derive(Debug, Clone)]
pub struct QuadFit {
    model: BallModel,
    surface_z_m: f64,
    spin: V3,
    bounced: bool,
    window: usize,
    min_samples: usize,
    gate_m: f64,
    t: [f64; WINDOW_MAX],
    p: [V3; WINDOW_MAX],
    head: usize,
    len: usize,
}

impl QuadFit {
    /// From settings (window clamped to [`WINDOW_MAX`]) and the planner's model (used only to
    /// tell a bounce from a hit and to carry the bounce's spin).
    pub fn new(cfg: &EstimatorConfig, model: BallModel, table: &TableGeometry) -> Self {
        Self {
            model,
            surface_z_m: table.height_m + model.radius_m,
            spin: [0.0; 3],
            bounced: false,
            window: cfg.window.clamp(3, WINDOW_MAX),
            min_samples: cfg.min_samples.max(3),
            gate_m: cfg.break_gate_m,
            t: [0.0; WINDOW_MAX],
            p: [[0.0; 3]; WINDOW_MAX],
            head: 0,
            len: 0,
        }
    }

    fn sample(&self, i: usize) -> (f64, V3) {
        let k = (self.head + i) % WINDOW_MAX;
        (self.t[k], self.p[k])
    }

    /// The fit's coefficients per axis `(c0, c1, c2)` around the latest time.
    fn fit(&self) -> Option<(f64, [Vector3<f64>; 3])> {
        if self.len < self.min_samples {
            return None;
        }
        let (t_last, _) = self.sample(self.len - 1);
        let mut ata = Matrix3::<f64>::zeros();
        let mut atb = [Vector3::<f64>::zeros(); 3];
        for i in 0..self.len {
            let (t, p) = self.sample(i);
            let tau = t - t_last;
            let row = Vector3::new(1.0, tau, tau * tau);
            ata += row * row.transpose();
            for k in 0..3 {
                atb[k] += row * p[k];
            }
        }
        let chol = ata.cholesky()?;
        let c = [
            chol.solve(&atb[0]),
            chol.solve(&atb[1]),
            chol.solve(&atb[2]),
        ];
        if c.iter().any(|v| !v.iter().all(|x| x.is_finite())) {
            return None;
        }
        Some((t_last, c))
    }
}

impl BallEstimator for QuadFit {
    fn reset(&mut self) {
        self.len = 0;
        self.head = 0;
        self.spin = [0.0; 3];
        self.bounced = false;
    }

    fn push(&mut self, t_s: f64, pos: [f32; 3]) {
        if !finite(pos, t_s) {
            return;
        }
        let p = [pos[0] as f64, pos[1] as f64, pos[2] as f64];
        if self.len > 0 && t_s <= self.sample(self.len - 1).0 {
            return; // out of order or duplicate time
        }
        if let Some((t_last, c)) = self.fit() {
            let tau = t_s - t_last;
            let pred: Vec3d = [0, 1, 2].map(|k| c[k][0] + c[k][1] * tau + c[k][2] * tau * tau);
            let d =
                ((pred[0] - p[0]).powi(2) + (pred[1] - p[1]).powi(2) + (pred[2] - p[2]).powi(2))
                    .sqrt();
            if d > self.gate_m {
                // A bounce (descending at table height) or a hit: start a new arc.
                let v = [c[0][1], c[1][1], c[2][1]];
                let at_table = (p[2] - self.surface_z_m).abs() < 0.05 && v[2] < 0.0;
                let (spin, bounced) = if at_table {
                    (self.model.bounce.apply(v, self.spin).1, true)
                } else {
                    ([0.0; 3], false)
                };
                self.len = 0;
                self.head = 0;
                self.spin = spin;
                self.bounced = bounced;
            }
        }
        if self.len == self.window {
            self.head = (self.head + 1) % WINDOW_MAX;
            self.len -= 1;
        }
        let k = (self.head + self.len) % WINDOW_MAX;
        self.t[k] = t_s;
        self.p[k] = p;
        self.len += 1;
    }

    fn estimate(&self) -> Option<BallEstimate> {
        let (t, c) = self.fit()?;
        Some(BallEstimate {
            t_s: t,
            pos: [c[0][0], c[1][0], c[2][0]],
            vel: [c[0][1], c[1][1], c[2][1]],
            acc: [2.0 * c[0][2], 2.0 * c[1][2], 2.0 * c[2][2]],
            spin: self.spin,
            bounced: self.bounced,
        })
    }
}

type Vec3d = [f64; 3];
/// The EKF's state: position, velocity, spin.
type State = SVector<f64, 9>;
type Cov = SMatrix<f64, 9, 9>;

/// Extended Kalman filter over (position, velocity, spin) with the planner's flight and bounce
/// model.
#[derive(Debug, Clone)]
pub struct Ekf {
    model: BallModel,
    table: TableGeometry,
    r_m2: f64,
    q_accel: f64,
    bounce_var: f64,
    spin_var: f64,
    q_spin: f64,
    gate_m: f64,
    x: State,
    cov: Cov,
    t: f64,
    live: bool,
    /// Spin (and its variance per component) the next arc starts with.
    spin0: (V3, f64),
    bounced: bool,
    init: [(f64, V3); 3],
    init_len: usize,
}

/// Longest integration sub-step inside the filter's prediction (s).
const EKF_DT_S_MAX: f64 = 0.002;

impl Ekf {
    /// From settings and the planner's model.
    pub fn new(cfg: &EstimatorConfig, model: BallModel, table: TableGeometry) -> Self {
        let spin_var = cfg.spin_sigma_radps.powi(2);
        Self {
            model,
            table,
            r_m2: cfg.noise_sigma_m.powi(2).max(1e-10),
            q_accel: cfg.accel_noise_mps2.powi(2),
            bounce_var: cfg.bounce_vel_sigma_mps.powi(2),
            spin_var,
            q_spin: if spin_var > 0.0 {
                cfg.spin_noise_radps.powi(2)
            } else {
                0.0
            },
            gate_m: cfg.break_gate_m,
            x: State::zeros(),
            cov: Cov::identity(),
            t: 0.0,
            live: false,
            spin0: ([0.0; 3], spin_var),
            bounced: false,
            init: [(0.0, [0.0; 3]); 3],
            init_len: 0,
        }
    }

    /// Propagates a state over `dt` with the hybrid model; returns the state (spin changed by
    /// any bounce) and whether it bounced on the table.
    fn propagate(&self, x: &State, dt: f64) -> (State, bool) {
        let mut p = [x[0], x[1], x[2]];
        let mut v = [x[3], x[4], x[5]];
        let mut w = [x[6], x[7], x[8]];
        let n = (dt / EKF_DT_S_MAX).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let mut bounced = false;
        let floor_z = self.table.height_m + self.model.radius_m;
        for _ in 0..n {
            let (p1, v1) = self.model.step_spin(p, v, w, h);
            if p1[2] < floor_z
                && v1[2] < 0.0
                && self.table.over_table(p1[0], p1[1])
                && p[2] >= floor_z
            {
                let (vb, wb) = self.model.bounce.apply(v1, w);
                v = vb;
                w = wb;
                p = [p1[0], p1[1], 2.0 * floor_z - p1[2]];
                bounced = true;
            } else {
                p = p1;
                v = v1;
            }
        }
        let mut out = State::zeros();
        for k in 0..3 {
            out[k] = p[k];
            out[k + 3] = v[k];
            out[k + 6] = w[k];
        }
        (out, bounced)
    }

    fn start(&mut self) {
        // Line fit through the buffered samples for the initial velocity.
        let n = self.init_len as f64;
        let tm = self.init[..self.init_len].iter().map(|s| s.0).sum::<f64>() / n;
        let den: f64 = self.init[..self.init_len]
            .iter()
            .map(|s| (s.0 - tm).powi(2))
            .sum();
        if den <= 1e-12 {
            return;
        }
        let (t_last, p_last) = self.init[self.init_len - 1];
        let mut v = [0.0; 3];
        for (k, vk) in v.iter_mut().enumerate() {
            let pm = self.init[..self.init_len]
                .iter()
                .map(|s| s.1[k])
                .sum::<f64>()
                / n;
            *vk = self.init[..self.init_len]
                .iter()
                .map(|s| (s.0 - tm) * (s.1[k] - pm))
                .sum::<f64>()
                / den;
        }
        let span = self.init[self.init_len - 1].0 - self.init[0].0;
        let var_v = 2.0 * self.r_m2 / (span * span) + 0.25;
        let (w, var_w) = self.spin0;
        self.x = State::from_column_slice(&[
            p_last[0], p_last[1], p_last[2], v[0], v[1], v[2], w[0], w[1], w[2],
        ]);
        self.cov = Cov::from_diagonal(&State::from_column_slice(&[
            self.r_m2, self.r_m2, self.r_m2, var_v, var_v, var_v, var_w, var_w, var_w,
        ]));
        self.t = t_last;
        self.live = true;
    }
}

impl BallEstimator for Ekf {
    fn reset(&mut self) {
        self.live = false;
        self.init_len = 0;
        self.spin0 = ([0.0; 3], self.spin_var);
        self.bounced = false;
    }

    fn push(&mut self, t_s: f64, pos: [f32; 3]) {
        if !finite(pos, t_s) {
            return;
        }
        let z = [pos[0] as f64, pos[1] as f64, pos[2] as f64];
        if !self.live {
            if self.init_len > 0 && t_s <= self.init[self.init_len - 1].0 {
                return;
            }
            if self.init_len == self.init.len() {
                self.init.rotate_left(1);
                self.init_len -= 1;
            }
            self.init[self.init_len] = (t_s, z);
            self.init_len += 1;
            if self.init_len == self.init.len() {
                self.start();
            }
            return;
        }
        let dt = t_s - self.t;
        if dt <= 0.0 {
            return;
        }
        // Predict, with a finite-difference Jacobian of the hybrid flow (spin columns only when
        // spin is estimated).
        let (xp, bounced) = self.propagate(&self.x, dt);
        let mut f = Cov::identity();
        let columns = if self.spin_var > 0.0 { 9 } else { 6 };
        for j in 0..columns {
            let eps = match j {
                0..3 => 1e-5,
                3..6 => 1e-4,
                _ => 1e-2,
            };
            let mut xj = self.x;
            xj[j] += eps;
            let (xpj, _) = self.propagate(&xj, dt);
            f.set_column(j, &((xpj - xp) / eps));
        }
        let q = self.q_accel;
        let mut qm = Cov::zeros();
        for k in 0..3 {
            qm[(k, k)] = q * dt.powi(3) / 3.0;
            qm[(k, k + 3)] = q * dt.powi(2) / 2.0;
            qm[(k + 3, k)] = q * dt.powi(2) / 2.0;
            qm[(k + 3, k + 3)] = q * dt + if bounced { self.bounce_var } else { 0.0 };
            qm[(k + 6, k + 6)] = self.q_spin * dt;
        }
        let cov_p = f * self.cov * f.transpose() + qm;
        // Gate: a sample far off the prediction means a hit (or a missed bounce): restart.
        let innov = Vector3::new(z[0] - xp[0], z[1] - xp[1], z[2] - xp[2]);
        if innov.norm() > self.gate_m + 3.0 * cov_p[(0, 0)].max(cov_p[(2, 2)]).sqrt() {
            // A hit, or a bounce the model placed wrongly: restart the arc, keeping what a bounce
            // at table height implies.
            let v = [self.x[3], self.x[4], self.x[5]];
            let w = [self.x[6], self.x[7], self.x[8]];
            let at_table =
                (z[2] - self.table.height_m - self.model.radius_m).abs() < 0.05 && v[2] < 0.0;
            let (spin0, bounced) = if at_table {
                let var = (0..3).map(|k| self.cov[(k + 6, k + 6)]).fold(0.0, f64::max);
                ((self.model.bounce.apply(v, w).1, var), true)
            } else {
                (([0.0; 3], self.spin_var), false)
            };
            self.reset();
            self.spin0 = spin0;
            self.bounced = bounced;
            self.push(t_s, pos);
            return;
        }
        self.bounced |= bounced;
        let mut h = SMatrix::<f64, 3, 9>::zeros();
        for k in 0..3 {
            h[(k, k)] = 1.0;
        }
        let s = h * cov_p * h.transpose() + Matrix3::identity() * self.r_m2;
        let Some(s_inv) = s.try_inverse() else { return };
        let k: SMatrix<f64, 9, 3> = cov_p * h.transpose() * s_inv;
        self.x = xp + k * innov;
        self.cov = (Cov::identity() - k * h) * cov_p;
        self.t = t_s;
    }

    fn estimate(&self) -> Option<BallEstimate> {
        if !self.live || !self.x.iter().all(|x| x.is_finite()) {
            return None;
        }
        let v = [self.x[3], self.x[4], self.x[5]];
        let w = [self.x[6], self.x[7], self.x[8]];
        Some(BallEstimate {
            t_s: self.t,
            pos: [self.x[0], self.x[1], self.x[2]],
            vel: v,
            acc: self.model.flight.accel(v, w),
            spin: w,
            bounced: self.bounced,
        })
    }
}

/// Builds the configured estimator.
pub fn build(
    cfg: &EstimatorConfig,
    model: BallModel,
    table: TableGeometry,
) -> Box<dyn BallEstimator> {
    match cfg.kind {
        EstimatorKind::QuadFit => Box::new(QuadFit::new(cfg, model, &table)),
        EstimatorKind::Ekf => Box::new(Ekf::new(cfg, model, table)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadfit_recovers_an_exact_parabola() {
        let mut q = QuadFit::new(
            &EstimatorConfig::default(),
            BallModel::new(&Default::default()),
            &TableGeometry::default(),
        );
        let (p0, v0, a) = ([0.3, -0.2, 1.0], [-5.0, 0.4, 2.0], [0.5, 0.0, -9.81]);
        let at = |t: f64| [0, 1, 2].map(|k| p0[k] + v0[k] * t + 0.5 * a[k] * t * t);
        let mut t_last = 0.0;
        for i in 0..31 {
            let t = i as f64 / 360.0;
            let p = at(t);
            q.push(t, [p[0] as f32, p[1] as f32, p[2] as f32]);
            t_last = t;
        }
        let e = q.estimate().unwrap();
        let p = at(t_last);
        for k in 0..3 {
            assert!((e.pos[k] - p[k]).abs() < 1e-5, "pos");
            assert!(
                (e.vel[k] - (v0[k] + a[k] * t_last)).abs() < 2e-3,
                "vel {k}: {}",
                e.vel[k]
            );
            assert!((e.acc[k] - a[k]).abs() < 0.2, "acc {k}: {}", e.acc[k]);
        }
    }

    #[test]
    fn the_ekf_estimates_spin_from_the_magnus_curve() {
        let model = BallModel::new(&Default::default());
        let table = TableGeometry::default();
        // A return's flight over the table, noise-free at 360 Hz, with and without topspin.
        let flight = |w: V3| {
            let mut ekf = Ekf::new(&EstimatorConfig::default(), model, table.clone());
            let (mut p, mut v) = ([2.8, 0.1, 1.05], [-5.5, 0.2, 1.2]);
            let dt = 1.0 / 360.0;
            for i in 0..120 {
                ekf.push(i as f64 * dt, [p[0] as f32, p[1] as f32, p[2] as f32]);
                let sub = dt / 4.0;
                for _ in 0..4 {
                    (p, v) = model.step_spin(p, v, w, sub);
                }
            }
            ekf.estimate().unwrap().spin
        };
        let top = flight([0.0, -60.0, 0.0]);
        assert!((top[1] + 60.0).abs() < 15.0, "topspin {top:?}");
        let none = flight([0.0; 3]);
        assert!(none[1].abs() < 10.0, "spinless {none:?}");
        // Off, it stays at the model's zero.
        let cfg = EstimatorConfig {
            spin_sigma_radps: 0.0,
            ..EstimatorConfig::default()
        };
        let mut ekf = Ekf::new(&cfg, model, table.clone());
        let (mut p, v) = ([2.8, 0.1, 1.05], [-5.5, 0.2, 0.8]);
        for i in 0..40 {
            ekf.push(i as f64 / 360.0, [p[0] as f32, p[1] as f32, p[2] as f32]);
            p = model.step_spin(p, v, [0.0, -60.0, 0.0], 1.0 / 360.0).0;
        }
        assert_eq!(ekf.estimate().map(|e| e.spin), Some([0.0; 3]));
    }

    #[test]
    fn degenerate_input_gives_no_estimate() {
        let cfg = EstimatorConfig::default();
        let model = BallModel::new(&Default::default());
        let table = TableGeometry::default();
        for mut e in [build(&cfg, model, table.clone()), {
            let c = EstimatorConfig {
                kind: EstimatorKind::QuadFit,
                ..cfg.clone()
            };
            build(&c, model, table.clone())
        }] {
            assert!(e.estimate().is_none(), "no samples");
            for _ in 0..40 {
                e.push(0.5, [1.0, 0.0, 1.0]); // identical samples, same time
            }
            assert!(e.estimate().is_none(), "identical samples");
            e.push(f64::NAN, [1.0, 0.0, 1.0]);
            e.push(0.6, [f32::NAN, 0.0, 1.0]);
            assert!(e.estimate().is_none(), "NaN");
        }
    }
}
