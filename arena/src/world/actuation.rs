//! Per-step actuation: joint targets, the spring servo's commands and corrections, carriage
//! drive, joint ranges and velocity caps, and the link bodies' velocities after each step.

use rapier3d::prelude::*;

use super::humanoid::{Humanoid, JointRef};
use super::servo::{
    CARRIAGE_KD, CARRIAGE_KP, CARRIAGE_SERVO, Servo, ServoMemory, SpringCommand, limit_velocity,
};
use super::{CARRIAGE_AXES, Side, World};
use crate::config::JointServo;

/// The spatial-axis index of a revolute joint's free axis (rapier-urdf frames it as x).
pub(crate) const REVOLUTE_AXIS: usize = 3;
/// The spatial-axis indices of the carriage's free axes (x, y, yaw).
pub(crate) const CARRIAGE_SPATIAL: [usize; 3] = [0, 1, 5];

impl World {
    /// Sets an actuated joint's PD target (rad) with its gains. A frozen joint ignores it.
    pub fn set_joint_target(&mut self, side: Side, k: usize, q: f32, kp: f32, kd: f32) {
        let h = &mut self.humanoids[side.index()];
        let JointRef::Live { link, .. } = h.joints[k] else {
            return;
        };
        h.targets[k] = q;
        if self.servo == JointServo::Motor
            && let Some(l) = self
                .multibody_joints
                .get_multibody_mut(h.multibody)
                .and_then(|m| m.link_mut(link))
        {
            l.joint.data.set_motor(JointAxis::AngX, q, 0.0, kp, kd);
        }
    }

    /// An actuated joint's position (rad) and velocity (rad/s); a frozen joint's angle and 0.
    pub fn joint_state(&self, side: Side, k: usize) -> (f32, f32) {
        match self.humanoids[side.index()].joints[k] {
            JointRef::Live { link, dof, .. } => {
                let h = &self.humanoids[side.index()];
                let Some(m) = self.multibody_joints.get_multibody(h.multibody) else {
                    return (0.0, 0.0);
                };
                let q = m
                    .link(link)
                    .map(|l| l.joint().coords()[REVOLUTE_AXIS])
                    .unwrap_or(0.0);
                let qd = m.generalized_velocity().get(dof).copied().unwrap_or(0.0);
                (q, qd)
            }
            JointRef::Frozen { angle } => (angle, 0.0),
        }
    }

    /// Under the spring servo: the physics step, a humanoid and its multibody.
    fn spring_parts(&mut self, side: Side) -> Option<(f32, &mut Humanoid, &mut Multibody)> {
        if self.servo != JointServo::Spring {
            return None;
        }
        let h = &mut self.humanoids[side.index()];
        let m = self.multibody_joints.get_multibody_mut(h.multibody)?;
        Some((self.params.dt, h, m))
    }

    /// Spring servo: moves every live joint's spring rest point so that the spring applies the
    /// effort-capped PD torque toward its target at the current state (call before each physics
    /// step). The motor servo needs nothing here: rapier's motor constraint does it.
    pub fn drive_joint_springs(&mut self, side: Side, servos: &[Servo]) {
        let Some((dt, h, m)) = self.spring_parts(side) else {
            return;
        };
        for ((j, &target), servo) in h.joints.iter().zip(&h.targets).zip(servos) {
            let JointRef::Live {
                link,
                dof,
                damping0,
                ..
            } = *j
            else {
                continue;
            };
            let qd = m.generalized_velocity()[dof];
            let Some(l) = m.link_mut(link) else {
                continue;
            };
            let q = l.joint().coords()[REVOLUTE_AXIS];
            let inv_m = h.inv_inertia[dof];
            let mem = &mut h.servo_memory[dof];
            let a_free = mem.a_free(qd, dt, inv_m);
            let cmd = servo.spring_command((q, qd), (target, 0.0), dt, (inv_m, a_free));
            *mem = ServoMemory {
                q,
                qd,
                cmd: Some(cmd),
                qd_reached: None,
            };
            l.joint.set_spring(REVOLUTE_AXIS, cmd.stiffness, cmd.rest);
            m.damping_mut()[dof] = damping0 + cmd.damping;
        }
    }

    /// Refreshes a humanoid's `inv_inertia` at the current configuration (the spring servo's
    /// only; once per control step is enough: the arm's inertia changes slowly).
    ///
    /// Each axis's servo sees the body with every other axis's implicit spring and damping in
    /// place (as the motor constraints are solved together), so its inverse inertia is
    /// `[A^-1]_ii` of `A = M + dt D + dt^2 K` less its own servo's terms: from the last step's
    /// factorisation `y = [A^-1]_ii` and its own terms `s = dt d_i + dt^2 k_i`,
    /// `x = y / (1 - s y)` (Sherman-Morrison). Before the first step, rapier's
    /// `dof_inverse_inertia` (`diag(M^-1)`) stands in.
    pub fn refresh_servo_inertia(&mut self, side: Side) {
        if self.servo != JointServo::Spring {
            return;
        }
        let dt = self.params.dt;
        let h = &mut self.humanoids[side.index()];
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        if !h.stepped {
            let d = m.dof_inverse_inertia(&self.bodies);
            for (o, &x) in h.inv_inertia.iter_mut().zip(d.iter()) {
                *o = x;
            }
            return;
        }
        for i in 0..h.inv_inertia.len() {
            let e = &mut h.impulse_response;
            e.fill(0.0);
            e[i] = 1.0;
            if !m.inv_augmented_mass().solve_mut(e) {
                continue;
            }
            let y = e[i];
            let s = h.servo_memory[i]
                .cmd
                .map_or(0.0, |c| dt * c.damping + dt * dt * c.stiffness);
            let x = y / (1.0 - s * y);
            if x.is_finite() && x > 0.0 {
                h.inv_inertia[i] = x;
            }
        }
    }

    /// Drives the carriage servo toward a reference position and velocity (x m, y m, yaw rad).
    pub fn drive_carriage(&mut self, side: Side, pos: [f32; 3], vel: [f32; 3]) {
        let dt = self.params.dt;
        let h = &mut self.humanoids[side.index()];
        let Some((link_id, dof)) = h.carriage else {
            return;
        };
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        let qd: [f32; 3] = std::array::from_fn(|k| m.generalized_velocity()[dof + k]);
        let mut cmds = [SpringCommand {
            stiffness: 0.0,
            rest: 0.0,
            damping: 0.0,
        }; 3];
        let Some(link) = m.link_mut(link_id) else {
            return;
        };
        for (k, axis) in CARRIAGE_AXES.into_iter().enumerate() {
            match self.servo {
                JointServo::Motor => {
                    link.joint
                        .data
                        .set_motor(axis, pos[k], vel[k], CARRIAGE_KP, CARRIAGE_KD);
                }
                JointServo::Spring => {
                    let q = link.joint().coords()[CARRIAGE_SPATIAL[k]];
                    let inv_m = h.inv_inertia[dof + k];
                    let mem = &mut h.servo_memory[dof + k];
                    let a_free = mem.a_free(qd[k], dt, inv_m);
                    cmds[k] = CARRIAGE_SERVO.spring_command(
                        (q, qd[k]),
                        (pos[k], vel[k]),
                        dt,
                        (inv_m, a_free),
                    );
                    *mem = ServoMemory {
                        q,
                        qd: qd[k],
                        cmd: Some(cmds[k]),
                        qd_reached: None,
                    };
                    link.joint
                        .set_spring(CARRIAGE_SPATIAL[k], cmds[k].stiffness, cmds[k].rest);
                }
            }
        }
        if self.servo == JointServo::Spring {
            for (k, cmd) in cmds.iter().enumerate() {
                m.damping_mut()[dof + k] = h.carriage_damping0[k] + cmd.damping;
            }
        }
    }

    /// After a physics step under the spring servo: where a joint's spring applied a force that
    /// differs from the capped PD law at the velocity the step reached (a swing's first step, when
    /// the other joints' torques accelerate this one more than the last step predicted), the
    /// generalized impulse along the joint that makes up the difference, spread through the
    /// inverse mass matrix as a motor row's impulse is. One pass over the joints, in order.
    /// Also records the velocity each axis reached for the next step's `a_free` estimate, before
    /// the limits and velocity caps change it (they are no force of the body's: counting them
    /// once made every capped swing's next step mispredict its saturation).
    pub fn correct_servo_forces(&mut self, side: Side, servos: &[Servo]) {
        let Some((dt, h, m)) = self.spring_parts(side) else {
            return;
        };
        for (mem, &v) in h
            .servo_memory
            .iter_mut()
            .zip(m.generalized_velocity().iter())
        {
            mem.qd_reached = Some(v);
        }
        for ((j, &target), servo) in h.joints.iter().zip(&h.targets).zip(servos) {
            let JointRef::Live { dof, .. } = *j else {
                continue;
            };
            let mem = h.servo_memory[dof];
            let Some(cmd) = mem.cmd else {
                continue;
            };
            let v = m.generalized_velocity()[dof];
            let c = servo.kp * dt + servo.kd;
            // The motor's law at the reached velocity, and what the spring applied.
            let f_pd = servo.kp * (target - mem.q - dt * v) - servo.kd * v;
            let f_cap = f_pd.clamp(-servo.effort, servo.effort);
            let pd_spring = cmd.stiffness == servo.kp;
            let applied = servo.effort.copysign(cmd.rest - mem.q);
            if (pd_spring && f_cap == f_pd) || (!pd_spring && f_cap == applied) {
                continue; // the common case: nothing to make up, no solve.
            }
            // The response to a unit impulse along `dof`: column `dof` of A^-1.
            let x = &mut h.impulse_response;
            x.fill(0.0);
            x[dof] = 1.0;
            if !m.inv_augmented_mass().solve_mut(x) || x[dof] <= 0.0 {
                continue;
            }
            let impulse = if pd_spring {
                // The spring was the PD law itself: remove the excess over the cap.
                (f_cap - f_pd) * dt
            } else {
                // The soft spring applied the cap; the law wants less once the step is known.
                (f_pd - applied) * dt / (1.0 + c * x[dof] * dt)
            };
            if impulse == 0.0 || !impulse.is_finite() {
                continue;
            }
            let x = &h.impulse_response;
            let mut gv = m.generalized_velocity_mut();
            for (g, r) in gv.iter_mut().zip(x.iter()) {
                *g += r * impulse;
            }
        }
    }

    /// After a physics step: with the spring servo (which has no limit constraints), a joint or
    /// carriage axis beyond its range gets the generalized impulse along that axis that stops it
    /// at the limit within a step (`limit_velocity`), spread over the whole multibody through its
    /// inverse mass matrix as a limit constraint's impulse is; then every live joint's velocity
    /// is capped at its URDF limit (both servos), and the blade's and pelvis's bodies get the
    /// velocities of the coordinates (what observations and ground truth read).
    pub fn enforce_limits(&mut self, side: Side, joints: &[crate::robot::JointInfo]) {
        let dt = self.params.dt;
        let spring = self.servo == JointServo::Spring;
        let h = &mut self.humanoids[side.index()];
        h.stepped = true;
        let Some(m) = self.multibody_joints.get_multibody_mut(h.multibody) else {
            return;
        };
        if spring {
            let mut axes = [(0usize, 0.0f32, [0.0f32; 2]); 3];
            if let Some((link_id, dof)) = h.carriage {
                let c = m
                    .link(link_id)
                    .map(|l| l.joint().coords())
                    .unwrap_or_default();
                for (k, a) in axes.iter_mut().enumerate() {
                    *a = (dof + k, c[CARRIAGE_SPATIAL[k]], h.carriage_range[k]);
                }
            }
            let carriage_axes = if h.carriage.is_some() { &axes[..] } else { &[] };
            let joint_axes = h
                .joints
                .iter()
                .zip(joints)
                .filter_map(|(j, info)| match *j {
                    JointRef::Live { link, dof, .. } => {
                        let q = m.link(link).map(|l| l.joint().coords()[REVOLUTE_AXIS])?;
                        Some((dof, q, [info.lower as f32, info.upper as f32]))
                    }
                    JointRef::Frozen { .. } => None,
                });
            let violations: [Option<(usize, f32, [f32; 2])>; LIMIT_HITS_PER_STEP_MAX] = {
                let mut v = [None; LIMIT_HITS_PER_STEP_MAX];
                let mut n = 0;
                for a in carriage_axes.iter().copied().chain(joint_axes) {
                    let (_, q, [lo, hi]) = a;
                    if (q > hi || q < lo) && n < LIMIT_HITS_PER_STEP_MAX {
                        v[n] = Some(a);
                        n += 1;
                    }
                }
                v
            };
            for (dof, q, [lo, hi]) in violations.into_iter().flatten() {
                let v = m.generalized_velocity()[dof];
                let target = limit_velocity(q, v, lo, hi, dt);
                if target == v {
                    continue;
                }
                // The response to a unit impulse along `dof`: column `dof` of M^-1.
                let x = &mut h.impulse_response;
                x.fill(0.0);
                x[dof] = 1.0;
                if !m.inv_augmented_mass().solve_mut(x) || x[dof] <= 0.0 {
                    continue;
                }
                let scale = (target - v) / x[dof];
                let mut gv = m.generalized_velocity_mut();
                for (g, r) in gv.iter_mut().zip(x.iter()) {
                    *g += r * scale;
                }
            }
        }
        for (j, info) in h.joints.iter().zip(joints) {
            if let JointRef::Live { dof, .. } = *j {
                let v_max = info.velocity as f32;
                let mut gv = m.generalized_velocity_mut();
                gv[dof] = gv[dof].clamp(-v_max, v_max);
            }
        }
        sync_body_velocities(m, &mut self.bodies, Some(&[h.paddle_body, h.base_body]));
    }

    /// Sets every link body of a humanoid to the velocity of its coordinates (the arena itself
    /// keeps only the blade's and the pelvis's in step: see [`World::enforce_limits`]).
    pub fn sync_link_velocities(&mut self, side: Side) {
        let h = &self.humanoids[side.index()];
        if let Some(m) = self.multibody_joints.get_multibody(h.multibody) {
            sync_body_velocities(m, &mut self.bodies, None);
        }
    }
}

/// Sets every link body's velocity from the multibody's generalized velocities (`v = J qd`, with
/// the jacobians of the configuration the step reached). After rapier's step the link bodies hold
/// velocities that are not those of the final generalized velocities (measured: a waist joint's
/// relative body velocity 3.99 rad/s against its 4.25 rad/s coordinate velocity in a swing), and
/// the arena's corrections, limits and caps change the coordinates after that; without this the
/// blade velocity in observations and ground truth would disagree with the joints'. Rapier
/// recomputes the bodies' velocities from the coordinates at the start of its next step.
fn sync_body_velocities(
    m: &Multibody,
    bodies: &mut RigidBodySet,
    only: Option<&[RigidBodyHandle]>,
) {
    let qd = m.generalized_velocity();
    for i in 0..m.num_links() {
        let Some(link) = m.link(i) else {
            continue;
        };
        let handle = link.rigid_body_handle();
        if only.is_some_and(|o| !o.contains(&handle)) {
            continue;
        }
        let j = m.body_jacobian(i);
        let mut v = [0.0f32; 6];
        for (column, &q) in j.column_iter().zip(qd.iter()) {
            for (out, &x) in v.iter_mut().zip(column.iter()) {
                *out += x * q;
            }
        }
        if let Some(rb) = bodies.get_mut(handle) {
            rb.set_linvel(Vector::new(v[0], v[1], v[2]), false);
            rb.set_angvel(Vector::new(v[3], v[4], v[5]), false);
        }
    }
}

/// Limit violations handled per humanoid per physics step (more are left to the next step).
const LIMIT_HITS_PER_STEP_MAX: usize = 8;
