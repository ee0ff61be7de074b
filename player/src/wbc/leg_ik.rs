//! Inverse kinematics of one leg: the joint angles that put a sole at a pose in the pelvis
//! frame, by damped least squares over the leg's joints (Nakamura and Hanafusa 1986; the same
//! solver as the arm's `arena::kinematics`, here with the 6-D pose error of a foot).

use nalgebra::{Isometry3, Matrix6, Vector3, Vector6};

use super::body::{BodyModel, Kinematics};

/// Damping of the least-squares step (rad or m); small: the legs are far from singular in any
/// stance the controller asks for, and the step is clamped anyway.
const DAMPING: f64 = 1e-3;
/// Largest change of one joint angle in one iteration (rad): keeps a far target stable.
const STEP_RAD_MAX: f64 = 0.3;
/// Iterations at most; each costs one forward kinematics of the whole body.
pub const ITERATIONS_MAX: usize = 8;
/// Pose error (m, rad) under which the solve stops.
const TOLERANCE: f64 = 1e-5;

/// The 6-D error (position, then rotation as a scaled axis) from `at` to `target`.
fn pose_error(at: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - at.translation.vector;
    let dr = (target.rotation * at.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Moves the joints of leg `foot` in `q` (robot order, rad) so that its sole reaches `target`
/// (pelvis frame), each joint kept in `[lower, upper]`; `kin` is scratch. Returns the
/// remaining position error (m).
#[allow(clippy::too_many_arguments)]
pub fn solve(
    model: &BodyModel,
    kin: &mut Kinematics,
    foot: usize,
    target: &Isometry3<f64>,
    q: &mut [f64],
    lower: &[f64],
    upper: &[f64],
) -> f64 {
    let leg = &model.legs[foot];
    let n = leg.len().min(6);
    let mut err = f64::INFINITY;
    for _ in 0..ITERATIONS_MAX {
        model.forward(q, kin);
        let sole = model.sole_pose(kin, foot);
        let e = pose_error(&sole, target);
        err = Vector3::new(e[0], e[1], e[2]).norm();
        if e.norm() < TOLERANCE {
            break;
        }
        let p = sole.translation.vector;
        let mut jac = Matrix6::<f64>::zeros();
        for (c, &j) in leg.iter().take(n).enumerate() {
            let (a, o) = kin.axes[j];
            let lin = a.cross(&(p - o));
            for r in 0..3 {
                jac[(r, c)] = lin[r];
                jac[(r + 3, c)] = a[r];
            }
        }
        let jt = jac.transpose();
        let mut normal = jt * jac;
        for d in 0..6 {
            normal[(d, d)] += DAMPING * DAMPING;
        }
        let Some(dq) = normal.cholesky().map(|ch| ch.solve(&(jt * e))) else {
            break;
        };
        for (c, &j) in leg.iter().take(n).enumerate() {
            let step = dq[c].clamp(-STEP_RAD_MAX, STEP_RAD_MAX);
            q[j] = (q[j] + step).clamp(lower[j], upper[j]);
        }
    }
    err
}
