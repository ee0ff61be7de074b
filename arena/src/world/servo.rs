//! The servo law: the effort-capped PD of every joint and carriage axis, and the implicit joint
//! springs that apply it without rapier's motor rows.

/// The effort-capped PD law of one servo axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    /// Stiffness (N m/rad or N/m).
    pub kp: f32,
    /// Damping (N m s/rad or N s/m).
    pub kd: f32,
    /// Force or torque cap (N m or N).
    pub effort: f32,
}

/// A spring command for one axis: stiffness, rest point and the damping to add to rapier's own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringCommand {
    /// Spring stiffness (N m/rad or N/m).
    pub stiffness: f32,
    /// Spring rest point (rad or m).
    pub rest: f32,
    /// Damping on top of the axis's base damping (N m s/rad or N s/m).
    pub damping: f32,
}

/// What a spring-servoed axis did last step, to estimate the acceleration that the rest of the
/// body gives it (`Servo::spring_command`'s `a_free`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoMemory {
    /// Position (rad or m) and velocity at the start of the last step.
    pub q: f32,
    /// Velocity at the start of the last step.
    pub qd: f32,
    /// The spring command of the last step; `None` before the first.
    pub cmd: Option<SpringCommand>,
    /// The velocity rapier's step reached, before the arena's corrections, limits and caps
    /// (which are no force of the body's); `None` if not recorded.
    pub qd_reached: Option<f32>,
}

impl ServoMemory {
    /// The acceleration the rest of the body gave this axis last step, given the velocity `qd`
    /// it reached: the observed one less what the servo's own force explains. Then remembers
    /// this step's state and command.
    pub fn a_free(&self, qd: f32, dt: f32, inv_m: f32) -> f32 {
        let qd = self.qd_reached.unwrap_or(qd);
        match self.cmd {
            Some(c) => {
                let f_servo = c.stiffness * (c.rest - self.q - dt * qd) - c.damping * qd;
                (qd - self.qd) / dt - inv_m * f_servo
            }
            None => 0.0,
        }
    }
}

/// Stiffness of the spring that applies a capped servo's constant force, as a fraction of the
/// servo's `kp`: soft enough that its implicit `k dt qd+` term is negligible beside the cap.
const SATURATED_STIFFNESS_FRACTION: f32 = 1e-3;

impl Servo {
    /// The implicit spring and damping that apply the force of rapier's force-based motor with
    /// the same gains and cap, at the state `(q, qd)` toward `(q*, qd*)` over a step `dt`.
    ///
    /// Both are backward-Euler PD laws. The motor's soft constraint solves
    /// `F = kp (q* - q - dt (qd+ - qd*)) + kd (qd* - qd+)` for the velocity `qd+` after the step,
    /// with its impulse capped at `effort dt`; the spring applies
    /// `F = k (rest - q - dt qd+) - d qd+` (rapier's `set_spring` and `damping`). Below the cap
    /// they agree for `k = kp`, `d = kd`, `rest = q* + (dt + kd / kp) qd*`. When the force the PD
    /// law gives exceeds the cap, the motor pushes with the cap: a soft spring
    /// (`SATURATED_STIFFNESS_FRACTION` of `kp`, no added damping) stretched to that force does
    /// the same, since its velocity terms are then negligible. The motor's implicit force is
    /// predicted from `qd+ = qd + dt (a_free + inv_m F)`:
    /// `F = (kp (q* - q) + c (qd* - qd - dt a_free)) / (1 + c dt inv_m)` with `c = kp dt + kd`,
    /// `inv_m` the axis's inverse inertia with every other axis free (`diag(M^-1)`) and `a_free`
    /// the acceleration everything else gives the axis (gravity, coupling), estimated from the
    /// last step ([`ServoMemory`]).
    pub fn spring_command(
        &self,
        state: (f32, f32),
        target: (f32, f32),
        dt: f32,
        (inv_m, a_free): (f32, f32),
    ) -> SpringCommand {
        let ((q, qd), (q_target, qd_target)) = (state, target);
        let c = self.kp * dt + self.kd;
        let f = (self.kp * (q_target - q) + c * (qd_target - qd - dt * a_free))
            / (1.0 + c * dt * inv_m);
        if f.abs() <= self.effort {
            SpringCommand {
                stiffness: self.kp,
                rest: q_target + (dt + self.kd / self.kp) * qd_target,
                damping: self.kd,
            }
        } else {
            let k = self.kp * SATURATED_STIFFNESS_FRACTION;
            SpringCommand {
                stiffness: k,
                rest: q + dt * qd + self.effort.copysign(f) / k,
                damping: 0.0,
            }
        }
    }
}

/// The velocity that stops a coordinate beyond `[lo, hi]` at the limit within `dt`: no motion
/// further out, and at most the return to the limit (unchanged inside the range).
pub fn limit_velocity(q: f32, qd: f32, lo: f32, hi: f32, dt: f32) -> f32 {
    if q > hi {
        qd.min((hi - q) / dt)
    } else if q < lo {
        qd.max((lo - q) / dt)
    } else {
        qd
    }
}

/// bang-bang reference within millimetres for a 35 kg humanoid (chosen).
pub const CARRIAGE_KP: f32 = 40_000.0;
/// Carriage servo damping (N s/m): about critical for the humanoid's mass (chosen).
pub const CARRIAGE_KD: f32 = 2_500.0;
/// Carriage force limit (N): 35 kg at 4.7 m/s^2 needs 165 N; headroom for tracking (chosen).
pub const CARRIAGE_FORCE_N_MAX: f32 = 3_000.0;
/// The carriage servo on every axis.
pub(crate) const CARRIAGE_SERVO: Servo = Servo {
    kp: CARRIAGE_KP,
    kd: CARRIAGE_KD,
    effort: CARRIAGE_FORCE_N_MAX,
};
