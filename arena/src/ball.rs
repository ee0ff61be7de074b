//! Ball flight and table bounce models, in f64, shared by the arena and by anything that needs
//! the same physics (tests, calibration).
//!
//! Flight: `a = g - k_d |v| v + k_m (omega x v)` (PHYSICS.md; HITTER's model plus Magnus), spin
//! constant in flight. Integrated with classical RK4 over each physics step, which keeps the
//! arena within micrometres of a fine-step reference (see the tests).

use crate::config::{BallConfig, TableConfig};

/// A 3-vector in f64.
pub type V3 = [f64; 3];

#[inline]
fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// Cross product.
#[inline]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// Euclidean norm.
#[inline]
pub fn norm(a: V3) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// The free-flight model's coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightModel {
    /// Gravity (m/s^2, positive down).
    pub gravity_mps2: f64,
    /// Quadratic drag coefficient (1/m).
    pub drag_per_m: f64,
    /// Magnus coefficient.
    pub magnus: f64,
}

impl FlightModel {
    /// The model an arena config describes.
    pub fn from_config(ball: &BallConfig, gravity_mps2: f64) -> Self {
        Self {
            gravity_mps2,
            drag_per_m: ball.drag_per_m,
            magnus: ball.magnus,
        }
    }

    /// Acceleration at velocity `v` with spin `w`.
    #[inline]
    pub fn accel(&self, v: V3, w: V3) -> V3 {
        let speed = norm(v);
        let m = cross(w, v);
        [
            -self.drag_per_m * speed * v[0] + self.magnus * m[0],
            -self.drag_per_m * speed * v[1] + self.magnus * m[1],
            -self.gravity_mps2 - self.drag_per_m * speed * v[2] + self.magnus * m[2],
        ]
    }

    /// One classical RK4 step of `(p, v)` over `dt` with constant spin `w`.
    #[inline]
    pub fn rk4(&self, p: V3, v: V3, w: V3, dt: f64) -> (V3, V3) {
        let a1 = self.accel(v, w);
        let v2 = add(v, scale(a1, dt / 2.0));
        let a2 = self.accel(v2, w);
        let v3 = add(v, scale(a2, dt / 2.0));
        let a3 = self.accel(v3, w);
        let v4 = add(v, scale(a3, dt));
        let a4 = self.accel(v4, w);
        let dp = scale(
            add(add(v, scale(v2, 2.0)), add(scale(v3, 2.0), v4)),
            dt / 6.0,
        );
        let dv = scale(
            add(add(a1, scale(a2, 2.0)), add(scale(a3, 2.0), a4)),
            dt / 6.0,
        );
        (add(p, dp), add(v, dv))
    }
}

/// Table bounce with spin coupling: the sliding/rolling impact of a hollow sphere on a plane
/// (Nakashima et al., "Modeling of rebound phenomenon of a rigid ball with friction and elastic
/// effects", 2010; the same structure as HITTER's `diag(C_h, C_h, -C_v)` with C_h derived from
/// friction and spin instead of fixed).
///
/// Vertical: `v_z+ = -C_v v_z-`. Tangential: the contact point's slip velocity
/// `u = v_t + omega x (-r z)` is reduced by the friction impulse `mu (1 + C_v) |v_z|`, up to the
/// rolling limit; a thin shell (`I = 2/3 m r^2`) reaches rolling when `u` has lost all of its
/// slip, which takes a tangential impulse of `0.4 m |u|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BounceModel {
    /// Vertical restitution C_v.
    pub restitution: f64,
    /// Coulomb friction during the impact.
    pub friction: f64,
    /// Ball radius.
    pub radius_m: f64,
}

impl BounceModel {
    /// The table bounce an arena config describes.
    pub fn table(table: &TableConfig, ball: &BallConfig) -> Self {
        Self {
            restitution: table.bounce_restitution,
            friction: table.bounce_friction,
            radius_m: ball.radius_m,
        }
    }

    /// Velocity and spin after bouncing on a horizontal surface, from those before.
    pub fn apply(&self, v: V3, w: V3) -> (V3, V3) {
        let r = self.radius_m;
        let vz_in = v[2].min(0.0);
        // Slip of the contact point (at -r z from the centre): v_t + w x (-r z).
        let wxr = cross(w, [0.0, 0.0, -r]);
        let u = [v[0] + wxr[0], v[1] + wxr[1]];
        let slip = (u[0] * u[0] + u[1] * u[1]).sqrt();
        let jn = (1.0 + self.restitution) * -vz_in; // normal impulse per unit mass
        // Tangential impulse per unit mass that brings slip to zero for a thin shell:
        // delta u = j_t (1/m + r^2/I) = j_t * 2.5 / m.
        let jt_roll = slip / 2.5;
        let jt = (self.friction * jn).min(jt_roll);
        let (dir_x, dir_y) = if slip > 1e-12 {
            (u[0] / slip, u[1] / slip)
        } else {
            (0.0, 0.0)
        };
        let jx = -jt * dir_x;
        let jy = -jt * dir_y;
        let v_out = [
            v[0] + jx,
            v[1] + jy,
            -self.restitution * vz_in + (v[2] - vz_in),
        ];
        // Angular impulse: r_c x J with r_c = (0, 0, -r), divided by I/m = 2/3 r^2.
        let dw = scale(cross([0.0, 0.0, -r], [jx, jy, 0.0]), 1.5 / (r * r));
        (v_out, add(w, dw))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_matches_a_parabola_without_drag() {
        let m = FlightModel {
            gravity_mps2: 9.81,
            drag_per_m: 0.0,
            magnus: 0.0,
        };
        let (mut p, mut v) = ([0.0, 0.0, 1.0], [3.0, 0.0, 2.0]);
        for _ in 0..250 {
            (p, v) = m.rk4(p, v, [0.0; 3], 0.002);
        }
        let t: f64 = 0.5;
        assert!((p[0] - 1.5).abs() < 1e-12);
        assert!((p[2] - (1.0 + 2.0 * t - 0.5 * 9.81 * t * t)).abs() < 1e-12);
        assert!((v[2] - (2.0 - 9.81 * t)).abs() < 1e-12);
    }

    #[test]
    fn spinless_bounce_keeps_vertical_restitution_and_loses_horizontal_speed() {
        let b = BounceModel {
            restitution: 0.9,
            friction: 0.2,
            radius_m: 0.02,
        };
        let (v, w) = b.apply([-5.0, 0.0, -2.6], [0.0; 3]);
        assert!((v[2] - 2.34).abs() < 1e-12);
        let retention = v[0] / -5.0;
        assert!((0.7..0.9).contains(&retention), "retention {retention}");
        // Friction at the bottom of a ball moving -x makes it spin about -y... topspin for -x.
        assert!(w[1].abs() > 10.0);
    }

    #[test]
    fn rolling_ball_keeps_its_speed() {
        let b = BounceModel {
            restitution: 0.9,
            friction: 0.5,
            radius_m: 0.02,
        };
        // Rolling along +x: contact point at rest, v = w x (r z) -> w_y = v / r.
        let (v, _) = b.apply([2.0, 0.0, -1.0], [0.0, 100.0, 0.0]);
        assert!((v[0] - 2.0).abs() < 1e-9);
    }
}
