//! Forward kinematics and damped-least-squares inverse kinematics over a robot's URDF chain, in
//! the player's own frame (x toward the opponent, z up, origin at the carriage anchor on the
//! floor). Players use it as their model of their own body; the arena never calls it while
//! stepping.

use nalgebra::{DMatrix, DVector, Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::robot::RobotModel;

/// One element of the chain from the base to the paddle.
#[derive(Debug, Clone)]
struct ChainJoint {
    /// Fixed transform parent -> joint frame.
    origin: Isometry3<f64>,
    /// Rotation axis in the joint frame, for revolute joints.
    axis: Option<Vector3<f64>>,
    /// Index into the robot's actuated joints.
    joint: Option<usize>,
}

/// Most actuated joints a paddle chain may have (the g1 arm and waist: 10).
pub const CHAIN_JOINTS_MAX: usize = 16;

/// The kinematic chain from the carriage through the base link to the paddle link.
#[derive(Debug, Clone)]
pub struct PaddleChain {
    elems: Vec<ChainJoint>,
    /// Actuated joints on the chain (robot indices), base to paddle.
    pub joints: Vec<usize>,
    /// Per chain joint (chain order), how freely the IK moves it: the solver takes the
    /// weighted least-norm step `W J^T (J W J^T + l^2 I)^-1 e`, so a joint of weight 0 stays where
    /// it is and one of weight 0.1 takes a tenth of the share it would at 1 (the default).
    weights: Vec<f64>,
    base_height_m: f64,
}

/// What an IK solve aims the blade at, and how long it tries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkGoal {
    /// Blade centre (the carriage's frame: own frame, m).
    pub target: Vector3<f64>,
    /// Face normal to match and its weight against the position error (None: the position
    /// alone).
    pub normal: Option<(Vector3<f64>, f64)>,
    /// Damped least-squares iterations at most.
    pub iterations: usize,
}

impl IkGoal {
    /// The blade centre at `target`, its normal free.
    pub fn position(target: Vector3<f64>, iterations: usize) -> Self {
        Self {
            target,
            normal: None,
            iterations,
        }
    }

    /// The blade centre at `target`, its face along `normal` with weight `normal_weight`.
    pub fn facing(
        target: Vector3<f64>,
        normal: Vector3<f64>,
        normal_weight: f64,
        iterations: usize,
    ) -> Self {
        Self {
            target,
            normal: Some((normal, normal_weight)),
            iterations,
        }
    }
}

/// The paddle's pose in the player's own frame.
#[derive(Debug, Clone, Copy)]
pub struct PaddlePose {
    /// Blade centre.
    pub pos: Vector3<f64>,
    /// Face normal (the link's +x).
    pub normal: Vector3<f64>,
}

fn rpy_iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

impl PaddleChain {
    /// The chain of a robot, with its base at `base_height_m` above the anchor.
    pub fn new(robot: &RobotModel, base_height_m: f64) -> Self {
        let mut elems = Vec::new();
        let mut link = robot.spec.paddle_link.clone();
        while link != robot.spec.base_link {
            let Some(j) = robot.urdf.joints.iter().find(|j| j.child.link == link) else {
                break;
            };
            let origin = rpy_iso(j.origin.xyz.0, j.origin.rpy.0);
            let joint = robot.joints.iter().position(|ji| ji.name == j.name);
            let axis = joint
                .map(|_| Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]).normalize());
            elems.push(ChainJoint {
                origin,
                axis,
                joint,
            });
            link = j.parent.link.clone();
        }
        elems.reverse();
        let joints: Vec<usize> = elems.iter().filter_map(|e| e.joint).collect();
        assert!(
            joints.len() <= CHAIN_JOINTS_MAX,
            "a paddle chain of {} joints exceeds CHAIN_JOINTS_MAX",
            joints.len()
        );
        let weights = vec![1.0; joints.len()];
        Self {
            elems,
            joints,
            weights,
            base_height_m,
        }
    }

    /// Sets the IK weight of the chain joints among `joints` (robot indices) to `weight`
    /// (clamped to [0, 1]): see the `weights` field.
    pub fn set_joint_weight(&mut self, joints: &[usize], weight: f64) {
        for (c, j) in self.joints.iter().enumerate() {
            if joints.contains(j) {
                self.weights[c] = weight.clamp(0.0, 1.0);
            }
        }
    }

    /// Paddle pose for joint angles `q` (robot order) and carriage `(x, y, yaw)`, with each
    /// chain joint's world axis and a point on it written to `axes` (chain order, as many as
    /// fit): what the analytic jacobian needs.
    fn forward_axes(
        &self,
        q: &[f64],
        base: [f64; 3],
        axes: &mut [(Vector3<f64>, Vector3<f64>)],
    ) -> PaddlePose {
        let mut t = Isometry3::from_parts(
            Translation3::new(base[0], base[1], self.base_height_m),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), base[2]),
        );
        let mut k = 0;
        for e in &self.elems {
            t *= e.origin;
            if let (Some(axis), Some(j)) = (e.axis, e.joint) {
                if let Some(slot) = axes.get_mut(k) {
                    *slot = (t.rotation * axis, t.translation.vector);
                }
                k += 1;
                let axis = nalgebra::Unit::new_normalize(axis);
                t *= UnitQuaternion::from_axis_angle(&axis, q[j]);
            }
        }
        PaddlePose {
            pos: t.translation.vector,
            normal: t.rotation * Vector3::x(),
        }
    }

    /// Paddle pose for joint angles `q` (robot order) and carriage `(x, y, yaw)`.
    pub fn forward(&self, q: &[f64], base: [f64; 3]) -> PaddlePose {
        let mut t = Isometry3::from_parts(
            Translation3::new(base[0], base[1], self.base_height_m),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), base[2]),
        );
        for e in &self.elems {
            t *= e.origin;
            if let (Some(axis), Some(j)) = (e.axis, e.joint) {
                let axis = nalgebra::Unit::new_normalize(axis);
                t *= UnitQuaternion::from_axis_angle(&axis, q[j]);
            }
        }
        PaddlePose {
            pos: t.translation.vector,
            normal: t.rotation * Vector3::x(),
        }
    }

    /// Damped least squares for the paddle centre (and, with a normal in `goal`, its normal):
    /// updates `q` in place for the chain joints, respecting `lower`/`upper`, with the carriage
    /// fixed at `base`. Returns the final position error (m). Allocates its small matrices; called
    /// at the control rate, not per physics step.
    pub fn solve(
        &self,
        q: &mut [f64],
        base: [f64; 3],
        goal: &IkGoal,
        lower: &[f64],
        upper: &[f64],
    ) -> f64 {
        self.solve_inner(q, &mut { base }, None, goal, lower, upper)
    }

    /// [`PaddleChain::solve`] over the whole chain from the carriage: the carriage `(x, y, yaw)`
    /// is solved too, within `base_range` (lowest, highest).
    pub fn solve_with_base(
        &self,
        q: &mut [f64],
        base: &mut [f64; 3],
        base_range: [[f64; 3]; 2],
        goal: &IkGoal,
        lower: &[f64],
        upper: &[f64],
    ) -> f64 {
        self.solve_inner(q, base, Some(base_range), goal, lower, upper)
    }

    fn solve_inner(
        &self,
        q: &mut [f64],
        base: &mut [f64; 3],
        base_range: Option<[[f64; 3]; 2]>,
        goal: &IkGoal,
        lower: &[f64],
        upper: &[f64],
    ) -> f64 {
        let IkGoal {
            target,
            normal,
            iterations,
        } = *goal;
        let n_joints = self.joints.len();
        let n = n_joints + if base_range.is_some() { 3 } else { 0 };
        let rows = if normal.is_some() { 6 } else { 3 };
        let damping = 0.05;
        let mut err = f64::INFINITY;
        for _ in 0..iterations {
            let mut axes = [(Vector3::zeros(), Vector3::zeros()); CHAIN_JOINTS_MAX];
            let p = self.forward_axes(q, *base, &mut axes);
            let mut e = DVector::zeros(rows);
            let dp = target - p.pos;
            e.fixed_rows_mut::<3>(0).copy_from(&dp);
            if let Some((nt, w)) = normal {
                e.fixed_rows_mut::<3>(3).copy_from(&((nt - p.normal) * w));
            }
            err = dp.norm();
            if e.norm() < 1e-4 {
                break;
            }
            // The analytic jacobian: a revolute joint with world axis `a` through `c` moves the
            // blade centre by `a x (pos - c)` and turns its normal by `a x normal`; the carriage
            // translates along its own x and y and turns about z through its centre.
            let mut jac = DMatrix::zeros(rows, n);
            for c in 0..n {
                let (dpos, dn) = if let Some(&(a, at)) = axes.get(c).filter(|_| c < n_joints) {
                    (a.cross(&(p.pos - at)), a.cross(&p.normal))
                } else {
                    let centre = Vector3::new(base[0], base[1], self.base_height_m);
                    match c - n_joints {
                        0 => (Vector3::new(1.0, 0.0, 0.0), Vector3::zeros()),
                        1 => (Vector3::new(0.0, 1.0, 0.0), Vector3::zeros()),
                        _ => {
                            let z = Vector3::z();
                            (z.cross(&(p.pos - centre)), z.cross(&p.normal))
                        }
                    }
                };
                jac.fixed_view_mut::<3, 1>(0, c).copy_from(&dpos);
                if let Some((_, w)) = normal {
                    jac.fixed_view_mut::<3, 1>(3, c).copy_from(&(dn * w));
                }
            }
            let mut jt = jac.transpose();
            for (c, &w) in self.weights.iter().enumerate() {
                jt.row_mut(c).scale_mut(w);
            }
            let a = &jac * &jt + DMatrix::identity(rows, rows) * (damping * damping);
            let Some(chol) = a.cholesky() else { break };
            let dq = &jt * chol.solve(&e);
            for (c, &j) in self.joints.iter().enumerate() {
                q[j] = (q[j] + dq[c].clamp(-0.3, 0.3)).clamp(lower[j], upper[j]);
            }
            if let Some([lo, hi]) = base_range {
                for k in 0..3 {
                    base[k] = (base[k] + dq[n_joints + k].clamp(-0.2, 0.2)).clamp(lo[k], hi[k]);
                }
            }
        }
        err
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let robot = RobotModel::load("g1").unwrap();
        let chain = PaddleChain::new(&robot, robot.spec.carriage_height_m);
        let mut q: Vec<f64> = robot.stance().iter().map(|&x| x as f64).collect();
        for (k, &j) in chain.joints.iter().enumerate() {
            q[j] += 0.1 * (k as f64 + 1.0).sin();
        }
        let base = [0.1, -0.2, 0.3];
        let mut axes = [(Vector3::zeros(), Vector3::zeros()); CHAIN_JOINTS_MAX];
        let p = chain.forward_axes(&q, base, &mut axes);
        let eps = 1e-6;
        for (c, &j) in chain.joints.iter().enumerate() {
            let mut q2 = q.clone();
            q2[j] += eps;
            let p2 = chain.forward(&q2, base);
            let (a, at) = axes[c];
            let fd = (p2.pos - p.pos) / eps;
            assert!((fd - a.cross(&(p.pos - at))).norm() < 1e-5, "joint {j}");
            let fdn = (p2.normal - p.normal) / eps;
            assert!((fdn - a.cross(&p.normal)).norm() < 1e-5, "joint {j} normal");
        }
        // IK reaches a reachable target.
        let target = chain.forward(&q, base).pos;
        let mut q0: Vec<f64> = robot.stance().iter().map(|&x| x as f64).collect();
        let (lo, hi): (Vec<f64>, Vec<f64>) =
            robot.joints.iter().map(|j| (j.lower, j.upper)).unzip();
        let err = chain.solve(&mut q0, base, &IkGoal::position(target, 30), &lo, &hi);
        assert!(err < 1e-3, "IK error {err}");
    }

    #[test]
    fn a_joint_of_weight_zero_stays_and_small_weights_move_less() {
        let robot = RobotModel::load("g1").unwrap();
        let (lo, hi): (Vec<f64>, Vec<f64>) =
            robot.joints.iter().map(|j| (j.lower, j.upper)).unzip();
        let stance: Vec<f64> = robot.stance().iter().map(|&x| x as f64).collect();
        let base = [0.0; 3];
        let target = PaddleChain::new(&robot, robot.spec.carriage_height_m)
            .forward(&stance, base)
            .pos
            + Vector3::new(0.05, -0.04, 0.03);
        let waist_motion = |weight: f64| {
            let mut chain = PaddleChain::new(&robot, robot.spec.carriage_height_m);
            chain.set_joint_weight(&robot.waist, weight);
            let mut q = stance.clone();
            let err = chain.solve(&mut q, base, &IkGoal::position(target, 40), &lo, &hi);
            let moved: f64 = robot.waist.iter().map(|&j| (q[j] - stance[j]).abs()).sum();
            (err, moved)
        };
        let (err1, moved1) = waist_motion(1.0);
        let (err02, moved02) = waist_motion(0.2);
        let (err0, moved0) = waist_motion(0.0);
        assert!(
            err1 < 1e-3 && err02 < 1e-3 && err0 < 1e-3,
            "{err1} {err02} {err0}"
        );
        assert_eq!(moved0, 0.0);
        assert!(
            moved02 < moved1,
            "waist moved {moved02} at 0.2, {moved1} at 1"
        );
    }
}
