//! The whole body's rigid-body model, read from the robot's URDF: every link's pose, the centre
//! of mass and its jacobian, point jacobians along a leg, and the feet's soles, all in the
//! pelvis frame. What the whole-body controller knows of its own body; the arena's rapier
//! bodies are built from the same URDF, and the tests check this model against them.
//!
//! Allocation-free after construction: [`BodyModel::forward`] writes into a [`Kinematics`]
//! sized once.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use arena::robot::RobotModel;

use crate::error::PlayerError;

/// One URDF link as the model holds it.
#[derive(Debug, Clone)]
struct BodyLink {
    /// URDF link name.
    name: String,
    /// The parent link's index (links are ordered parents first; the base has none).
    parent: Option<usize>,
    /// The joint frame in the parent link's frame (the URDF joint origin).
    origin: Isometry3<f64>,
    /// The revolute joint's axis (joint frame) and its index among the robot's actuated
    /// joints; None for a fixed joint and the base.
    joint: Option<(Vector3<f64>, usize)>,
    /// Mass (kg).
    mass: f64,
    /// Centre of mass in the link frame (m).
    com: Vector3<f64>,
}

/// A foot's sole: the bottom face of its link's collision box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sole {
    /// The foot link's index in the model.
    pub link: usize,
    /// The sole's centre in the foot link's frame (m).
    pub centre: Vector3<f64>,
    /// Half length (along the link's x) and half width (along y) (m).
    pub half_size: [f64; 2],
}

/// The links' poses for one configuration (pelvis frame) and each actuated joint's axis and
/// position there.
#[derive(Debug, Clone)]
pub struct Kinematics {
    /// Per link: its frame in the pelvis frame.
    pub poses: Vec<Isometry3<f64>>,
    /// Per actuated joint (robot order): its axis (unit) and a point on it, pelvis frame.
    pub axes: Vec<(Vector3<f64>, Vector3<f64>)>,
}

/// The robot's rigid-body model (see the module doc).
#[derive(Debug, Clone)]
pub struct BodyModel {
    links: Vec<BodyLink>,
    /// Per actuated joint (robot order): the link it moves (its child link).
    joint_link: Vec<usize>,
    /// Per link, per actuated joint: whether the joint is on the path from the base to the
    /// link (so the link moves with it). Flattened `links x joints`.
    moved_by: Vec<bool>,
    total_mass: f64,
    /// The soles, left then right (the robot spec's `foot_links`).
    pub soles: [Sole; 2],
    /// Per foot (left, right): the actuated joints from the pelvis down to it (robot indices).
    pub legs: [Vec<usize>; 2],
}

fn rpy_iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

impl BodyModel {
    /// The model of a robot: its URDF tree from the base link, masses and centres of mass,
    /// the soles from the foot links' collision boxes. Refused when a foot has no box or the
    /// URDF's tree does not reach every actuated joint.
    pub fn new(robot: &RobotModel) -> Result<Self, PlayerError> {
        let urdf = &robot.urdf;
        let link_index = |name: &str| urdf.links.iter().position(|l| l.name == name);
        let mut order: Vec<usize> = Vec::with_capacity(urdf.links.len());
        let mut links: Vec<BodyLink> = Vec::with_capacity(urdf.links.len());
        let base = link_index(&robot.spec.base_link)
            .ok_or_else(|| PlayerError::Config("the base link is not in the URDF".into()))?;
        let inertial = |i: usize| {
            let l = &urdf.links[i];
            let o = &l.inertial.origin;
            (l.inertial.mass.value, Vector3::from(o.xyz.0))
        };
        let (m, c) = inertial(base);
        order.push(base);
        links.push(BodyLink {
            name: urdf.links[base].name.clone(),
            parent: None,
            origin: Isometry3::identity(),
            joint: None,
            mass: m,
            com: c,
        });
        // Breadth-first from the base: parents always precede children.
        let mut k = 0;
        while k < order.len() {
            let parent_name = &urdf.links[order[k]].name;
            for j in urdf.joints.iter().filter(|j| &j.parent.link == parent_name) {
                let child = link_index(&j.child.link).ok_or_else(|| {
                    PlayerError::Config(format!("joint '{}' names no link", j.name))
                })?;
                let joint = robot
                    .joints
                    .iter()
                    .position(|ji| ji.name == j.name)
                    .map(|idx| (Vector3::from(j.axis.xyz.0).normalize(), idx));
                let (m, c) = inertial(child);
                order.push(child);
                links.push(BodyLink {
                    name: j.child.link.clone(),
                    parent: Some(k),
                    origin: rpy_iso(j.origin.xyz.0, j.origin.rpy.0),
                    joint,
                    mass: m,
                    com: c,
                });
            }
            k += 1;
        }
        let n = robot.num_joints();
        let mut joint_link = vec![usize::MAX; n];
        for (i, l) in links.iter().enumerate() {
            if let Some((_, j)) = l.joint {
                joint_link[j] = i;
            }
        }
        if joint_link.contains(&usize::MAX) {
            return Err(PlayerError::Config(
                "an actuated joint is not below the base link".into(),
            ));
        }
        let mut moved_by = vec![false; links.len() * n];
        for i in 0..links.len() {
            let mut at = Some(i);
            while let Some(a) = at {
                if let Some((_, j)) = links[a].joint {
                    moved_by[i * n + j] = true;
                }
                at = links[a].parent;
            }
        }
        let total_mass = links.iter().map(|l| l.mass).sum();
        let model_index = |name: &str| -> Result<usize, PlayerError> {
            let u = link_index(name)
                .ok_or_else(|| PlayerError::Config(format!("foot link '{name}' not found")))?;
            order
                .iter()
                .position(|&o| o == u)
                .ok_or_else(|| PlayerError::Config(format!("foot link '{name}' not below base")))
        };
        let sole = |name: &str| -> Result<Sole, PlayerError> {
            let link = model_index(name)?;
            let u = order[link];
            let c = urdf.links[u]
                .collision
                .iter()
                .find_map(|c| match c.geometry {
                    arena::robot::urdf_rs::Geometry::Box { size } => Some((c.origin.xyz.0, size.0)),
                    _ => None,
                })
                .ok_or_else(|| {
                    PlayerError::Config(format!("foot link '{name}' has no collision box"))
                })?;
            let (xyz, size) = c;
            Ok(Sole {
                link,
                centre: Vector3::new(xyz[0], xyz[1], xyz[2] - size[2] / 2.0),
                half_size: [size[0] / 2.0, size[1] / 2.0],
            })
        };
        let feet = &robot.spec.foot_links;
        let soles = [sole(&feet[0])?, sole(&feet[1])?];
        let legs = soles.map(|s| {
            let mut joints = Vec::new();
            let mut at = Some(s.link);
            while let Some(a) = at {
                if let Some((_, j)) = links[a].joint {
                    joints.push(j);
                }
                at = links[a].parent;
            }
            joints.reverse();
            joints
        });
        Ok(Self {
            links,
            joint_link,
            moved_by,
            total_mass,
            soles,
            legs,
        })
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    /// The model's index of a URDF link.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Number of links.
    pub fn num_links(&self) -> usize {
        self.links.len()
    }

    /// A [`Kinematics`] buffer for this model.
    pub fn kinematics(&self) -> Kinematics {
        Kinematics {
            poses: vec![Isometry3::identity(); self.links.len()],
            axes: vec![(Vector3::zeros(), Vector3::zeros()); self.joint_link.len()],
        }
    }

    /// Forward kinematics for joint angles `q` (rad, robot order), pelvis frame.
    pub fn forward(&self, q: &[f64], out: &mut Kinematics) {
        for (i, l) in self.links.iter().enumerate() {
            let parent = l.parent.map_or(Isometry3::identity(), |p| out.poses[p]);
            let frame = parent * l.origin;
            out.poses[i] = match l.joint {
                Some((axis, j)) => {
                    out.axes[j] = (frame.rotation * axis, frame.translation.vector);
                    let turn = UnitQuaternion::from_scaled_axis(axis * q[j]);
                    frame * Isometry3::from_parts(Translation3::identity(), turn)
                }
                None => frame,
            };
        }
    }

    /// The centre of mass (pelvis frame, m).
    pub fn com(&self, kin: &Kinematics) -> Vector3<f64> {
        let mut c = Vector3::zeros();
        for (l, pose) in self.links.iter().zip(&kin.poses) {
            c += l.mass * pose.transform_point(&Point3::from(l.com)).coords;
        }
        c / self.total_mass
    }

    /// The centre of mass's jacobian with respect to the joint angles (pelvis frame): column
    /// `j` of `out` (3 x joints, one slice per column) is `d com / d q_j`.
    pub fn com_jacobian(&self, kin: &Kinematics, out: &mut [Vector3<f64>]) {
        let n = self.joint_link.len();
        out.fill(Vector3::zeros());
        for (i, (l, pose)) in self.links.iter().zip(&kin.poses).enumerate() {
            if l.mass == 0.0 {
                continue;
            }
            let p = pose.transform_point(&Point3::from(l.com)).coords;
            for (j, col) in out.iter_mut().enumerate() {
                if self.moved_by[i * n + j] {
                    let (a, o) = kin.axes[j];
                    *col += a.cross(&(p - o)) * (l.mass / self.total_mass);
                }
            }
        }
    }

    /// The generalized gravity force on joint `j` of the links it moves, with gravity `g`
    /// (pelvis frame, m/s^2): `sum_i (a_j x (p_i - o_j)) . (m_i g)` (N m). A joint's
    /// actuator holds its links still against gravity with the opposite torque.
    pub fn gravity_torque(&self, kin: &Kinematics, j: usize, g: &Vector3<f64>) -> f64 {
        let n = self.joint_link.len();
        let (a, o) = kin.axes[j];
        let mut tau = 0.0;
        for (i, (l, pose)) in self.links.iter().zip(&kin.poses).enumerate() {
            if self.moved_by[i * n + j] && l.mass > 0.0 {
                let p = pose.transform_point(&Point3::from(l.com)).coords;
                tau += a.cross(&(p - o)).dot(&(g * l.mass));
            }
        }
        tau
    }

    /// Whether joint `j` moves link `link`.
    pub fn moves(&self, j: usize, link: usize) -> bool {
        self.moved_by[link * self.joint_link.len() + j]
    }

    /// The sole's pose (centre, link orientation) of foot `f` (pelvis frame).
    pub fn sole_pose(&self, kin: &Kinematics, f: usize) -> Isometry3<f64> {
        let s = &self.soles[f];
        kin.poses[s.link]
            * Isometry3::from_parts(Translation3::from(s.centre), UnitQuaternion::identity())
    }
}
