//! Freezing joints and merging rigid links: a URDF rewrite that removes every link which does not
//! move relative to its parent, so rapier simulates only the bodies that play.
//!
//! Rapier's multibody builds a dense `n x n` mass matrix every step with two quadratic forms per
//! link, links without a degree of freedom included, so a link welded to its parent (the head, the
//! paddle) or a limb held at a fixed pose (carriage mode's legs and free arm) costs as much as a
//! moving one. [`merge_rigid_links`] turns each frozen revolute joint into a fixed joint at its
//! frozen angle, then folds every fixed joint's child into its parent: its collision and visual
//! shapes move onto the parent with their poses composed, its mass and inertia are added to the
//! parent's (parallel-axis theorem), and its child joints are re-attached to the parent with their
//! origins composed. The rigid body the result describes is the same: same shapes at the same
//! places, same total mass, centre of mass and inertia (tested below).
//!
//! [`MergedUrdf::hosts`] says, for every link of the original URDF, which kept link carries it and
//! where, so tools can still draw every link and the arena can find the paddle blade.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs;

use crate::error::ArenaError;

/// Where an original URDF link ended up after merging.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkHost {
    /// The original link's name.
    pub link: String,
    /// Index of the kept link that carries it, in [`MergedUrdf::robot`]'s links.
    pub host: usize,
    /// The original link's frame in the host link's frame.
    pub offset: Isometry3<f64>,
}

/// A URDF with its rigid links merged.
#[derive(Debug, Clone)]
pub struct MergedUrdf {
    /// The rewritten robot: kept links (original order), live joints (original order).
    pub robot: urdf_rs::Robot,
    /// Every original link, in the original URDF's order.
    pub hosts: Vec<LinkHost>,
    /// For every kept link (index as in `robot.links`), the original link each of its collision
    /// elements came from, in order.
    pub collision_sources: Vec<Vec<String>>,
}

impl MergedUrdf {
    /// The host entry of an original link.
    pub fn host_of(&self, link: &str) -> Option<&LinkHost> {
        self.hosts.iter().find(|h| h.link == link)
    }
}

fn pose_to_iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

fn iso_to_pose(t: &Isometry3<f64>) -> urdf_rs::Pose {
    let (r, p, y) = t.rotation.euler_angles();
    urdf_rs::Pose {
        xyz: urdf_rs::Vec3([t.translation.x, t.translation.y, t.translation.z]),
        rpy: urdf_rs::Vec3([r, p, y]),
    }
}

fn inertia_matrix(i: &urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    )
}

/// One body's mass properties in a host frame.
#[derive(Debug, Clone, Copy)]
struct MassPart {
    mass_kg: f64,
    com: Vector3<f64>,
    /// Inertia about `com`, axes of the host frame (kg m^2).
    inertia: Matrix3<f64>,
}

impl MassPart {
    fn of(inertial: &urdf_rs::Inertial, link_in_host: &Isometry3<f64>) -> MassPart {
        let frame = link_in_host * pose_to_iso(&inertial.origin);
        let r = frame.rotation.to_rotation_matrix();
        MassPart {
            mass_kg: inertial.mass.value,
            com: frame.translation.vector,
            inertia: r.matrix() * inertia_matrix(&inertial.inertia) * r.matrix().transpose(),
        }
    }

    /// The combined body (parallel-axis theorem); `None` for no mass at all.
    fn combine(parts: &[MassPart]) -> Option<MassPart> {
        let mass_kg: f64 = parts.iter().map(|p| p.mass_kg).sum();
        if mass_kg <= 0.0 {
            return None;
        }
        let com = parts
            .iter()
            .map(|p| p.com * p.mass_kg)
            .sum::<Vector3<f64>>()
            / mass_kg;
        let mut inertia = Matrix3::zeros();
        for p in parts {
            let d = p.com - com;
            inertia +=
                p.inertia + p.mass_kg * (Matrix3::identity() * d.dot(&d) - d * d.transpose());
        }
        Some(MassPart {
            mass_kg,
            com,
            inertia,
        })
    }

    fn to_inertial(self) -> urdf_rs::Inertial {
        let i = self.inertia;
        urdf_rs::Inertial {
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3([self.com.x, self.com.y, self.com.z]),
                rpy: urdf_rs::Vec3([0.0; 3]),
            },
            mass: urdf_rs::Mass {
                value: self.mass_kg,
            },
            inertia: urdf_rs::Inertia {
                ixx: i[(0, 0)],
                ixy: i[(0, 1)],
                ixz: i[(0, 2)],
                iyy: i[(1, 1)],
                iyz: i[(1, 2)],
                izz: i[(2, 2)],
            },
        }
    }
}

/// A kept link being assembled.
struct Kept {
    link: urdf_rs::Link,
    sources: Vec<String>,
    parts: Vec<MassPart>,
    absorbed: bool,
}

/// Rewrites `robot` with the joints in `frozen` (name to angle, rad) held at those angles and
/// every rigid link merged into its nearest moving ancestor. Errors on a frozen joint that is not
/// a revolute joint of the URDF, and on a URDF that is not a tree with one root.
pub fn merge_rigid_links(
    robot: &urdf_rs::Robot,
    frozen: &BTreeMap<String, f64>,
) -> Result<MergedUrdf, ArenaError> {
    check_frozen(robot, frozen)?;
    let (parent_joint, root) = parent_joints(robot)?;
    let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
    let rigid = |j: &urdf_rs::Joint| {
        j.joint_type == urdf_rs::JointType::Fixed || frozen.contains_key(&j.name)
    };

    // Kept links: the root and every child of a moving joint, in the original order.
    let kept_ids: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none_or(|j| !rigid(&robot.joints[j])))
        .collect();
    let mut kept: Vec<Kept> = kept_ids
        .iter()
        .map(|&i| {
            let l = &robot.links[i];
            Kept {
                link: urdf_rs::Link {
                    name: l.name.clone(),
                    inertial: l.inertial.clone(),
                    visual: l.visual.clone(),
                    collision: l.collision.clone(),
                },
                sources: vec![l.name.clone(); l.collision.len()],
                parts: vec![MassPart::of(&l.inertial, &Isometry3::identity())],
                absorbed: false,
            }
        })
        .collect();

    // Host and offset of every link, resolved from the root down.
    let order = tree_order(robot, root)?;
    let mut host: Vec<Option<(usize, Isometry3<f64>)>> = vec![None; robot.links.len()];
    host[root] = Some((0, Isometry3::identity()));
    let mut joints = Vec::new();
    for &l in &order[1..] {
        let ji = parent_joint[l].unwrap_or_else(|| unreachable!("only the root has no parent"));
        let j = &robot.joints[ji];
        let p = link_index(&j.parent.link).unwrap_or_else(|| unreachable!("checked above"));
        let (p_host, p_offset) = host[p].unwrap_or_else(|| unreachable!("parents come first"));
        let joint_in_host = p_offset * pose_to_iso(&j.origin);
        if rigid(j) {
            let angle = frozen.get(&j.name).copied().unwrap_or(0.0);
            let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            let turn = match Unit::try_new(axis, 1e-12) {
                Some(axis) if angle != 0.0 => UnitQuaternion::from_axis_angle(&axis, angle),
                _ => UnitQuaternion::identity(),
            };
            let offset = joint_in_host * Isometry3::from_parts(Translation3::identity(), turn);
            host[l] = Some((p_host, offset));
            kept[p_host].absorb(&robot.links[l], &offset);
        } else {
            let me = kept_ids
                .iter()
                .position(|&i| i == l)
                .unwrap_or_else(|| unreachable!("children of moving joints are kept"));
            host[l] = Some((me, Isometry3::identity()));
            let mut j = j.clone();
            j.parent.link = kept[p_host].link.name.clone();
            j.origin = iso_to_pose(&joint_in_host);
            joints.push((ji, j));
        }
    }
    joints.sort_by_key(|(ji, _)| *ji);
    Ok(assemble(robot, kept, &host, joints))
}

impl Kept {
    /// Takes in a rigidly attached link `src` at `offset` in this link's frame: its collision
    /// and visual shapes, and its mass.
    fn absorb(&mut self, src: &urdf_rs::Link, offset: &Isometry3<f64>) {
        for c in &src.collision {
            let mut c = c.clone();
            c.origin = iso_to_pose(&(offset * pose_to_iso(&c.origin)));
            self.link.collision.push(c);
            self.sources.push(src.name.clone());
        }
        for v in &src.visual {
            let mut v = v.clone();
            v.origin = iso_to_pose(&(offset * pose_to_iso(&v.origin)));
            self.link.visual.push(v);
        }
        self.parts.push(MassPart::of(&src.inertial, offset));
        self.absorbed = true;
    }
}

/// Refuses a frozen joint that is not a revolute joint of the URDF.
fn check_frozen(robot: &urdf_rs::Robot, frozen: &BTreeMap<String, f64>) -> Result<(), ArenaError> {
    for name in frozen.keys() {
        match robot.joints.iter().find(|j| &j.name == name) {
            Some(j) if j.joint_type == urdf_rs::JointType::Revolute => {}
            Some(j) => {
                return Err(ArenaError::Robot(format!(
                    "frozen joint '{name}' is {:?}: only revolute joints can be frozen",
                    j.joint_type
                )));
            }
            None => {
                return Err(ArenaError::Robot(format!(
                    "frozen joint '{name}' is not a URDF joint"
                )));
            }
        }
    }
    Ok(())
}

/// Each link's parent joint (index into `robot.joints`), and the one root link; refuses a joint
/// naming an unknown link, a link with two parents, and a URDF with other than one root.
fn parent_joints(robot: &urdf_rs::Robot) -> Result<(Vec<Option<usize>>, usize), ArenaError> {
    let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        let c = link_index(&j.child.link).ok_or_else(|| {
            ArenaError::Robot(format!("joint '{}' has unknown child link", j.name))
        })?;
        link_index(&j.parent.link).ok_or_else(|| {
            ArenaError::Robot(format!("joint '{}' has unknown parent link", j.name))
        })?;
        if parent_joint[c].replace(ji).is_some() {
            return Err(ArenaError::Robot(format!(
                "link '{}' has two parent joints",
                j.child.link
            )));
        }
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    let [root] = roots[..] else {
        return Err(ArenaError::Robot(format!(
            "the URDF must have one root link, it has {}",
            roots.len()
        )));
    };
    Ok((parent_joint, root))
}

/// The links in breadth-first order from the root; refuses links the root does not reach.
fn tree_order(robot: &urdf_rs::Robot, root: usize) -> Result<Vec<usize>, ArenaError> {
    let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
    let mut order = vec![root];
    let mut k = 0;
    while k < order.len() {
        let l = order[k];
        k += 1;
        for j in robot
            .joints
            .iter()
            .filter(|j| j.parent.link == robot.links[l].name)
        {
            if let Some(c) = link_index(&j.child.link) {
                order.push(c);
            }
        }
    }
    if order.len() != robot.links.len() {
        return Err(ArenaError::Robot(
            "the URDF's links do not form one tree".into(),
        ));
    }
    Ok(order)
}

/// The merged URDF from the kept links (their masses combined where they absorbed others), the
/// moving joints, and every original link's host.
fn assemble(
    robot: &urdf_rs::Robot,
    kept: Vec<Kept>,
    host: &[Option<(usize, Isometry3<f64>)>],
    joints: Vec<(usize, urdf_rs::Joint)>,
) -> MergedUrdf {
    let hosts = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let (h, offset) = host[i].unwrap_or_else(|| unreachable!("every link was reached"));
            LinkHost {
                link: l.name.clone(),
                host: h,
                offset,
            }
        })
        .collect();
    let mut links = Vec::with_capacity(kept.len());
    let mut collision_sources = Vec::with_capacity(kept.len());
    for mut k in kept {
        if k.absorbed
            && let Some(m) = MassPart::combine(&k.parts)
        {
            k.link.inertial = m.to_inertial();
        }
        links.push(k.link);
        collision_sources.push(k.sources);
    }
    MergedUrdf {
        robot: urdf_rs::Robot {
            name: robot.name.clone(),
            links,
            joints: joints.into_iter().map(|(_, j)| j).collect(),
            materials: robot.materials.clone(),
        },
        hosts,
        collision_sources,
    }
}

/// Forward kinematics of a URDF tree at the given joint angles (rad, by joint name; missing
/// joints at 0): every link's frame relative to the root.
pub fn link_frames(
    robot: &urdf_rs::Robot,
    angles: &BTreeMap<String, f64>,
) -> BTreeMap<String, Isometry3<f64>> {
    let mut out = BTreeMap::new();
    let children = |name: &str| {
        robot
            .joints
            .iter()
            .filter(|j| j.parent.link == name)
            .collect::<Vec<_>>()
    };
    let Some(root) = robot
        .links
        .iter()
        .find(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
    else {
        return out;
    };
    let mut stack = vec![(root.name.clone(), Isometry3::identity())];
    while let Some((name, frame)) = stack.pop() {
        for j in children(&name) {
            let angle = angles.get(&j.name).copied().unwrap_or(0.0);
            let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            let turn = match (
                j.joint_type == urdf_rs::JointType::Fixed,
                Unit::try_new(axis, 1e-12),
            ) {
                (false, Some(axis)) => Rotation3::from_axis_angle(&axis, angle).into(),
                _ => UnitQuaternion::identity(),
            };
            let child = frame
                * pose_to_iso(&j.origin)
                * Isometry3::from_parts(Translation3::identity(), turn);
            stack.push((j.child.link.clone(), child));
        }
        out.insert(name, frame);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::RobotModel;

    /// The whole robot's mass, centre of mass and inertia about it, in the root frame.
    fn whole_body(robot: &urdf_rs::Robot, angles: &BTreeMap<String, f64>) -> MassPart {
        let frames = link_frames(robot, angles);
        let parts: Vec<MassPart> = robot
            .links
            .iter()
            .map(|l| MassPart::of(&l.inertial, &frames[&l.name]))
            .collect();
        MassPart::combine(&parts).unwrap()
    }

    fn check_robot(name: &str) {
        let model = RobotModel::load(name).unwrap();
        let stance: BTreeMap<String, f64> = model
            .joints
            .iter()
            .map(|j| (j.name.clone(), j.stance))
            .collect();
        let frozen: BTreeMap<String, f64> = model
            .spec
            .frozen_joints
            .iter()
            .map(|n| (n.clone(), stance[n]))
            .collect();
        assert!(!frozen.is_empty(), "{name} lists frozen joints");
        let merged = merge_rigid_links(&model.urdf, &frozen).unwrap();
        // Fewer links, one per moving joint plus the root; no fixed joints left.
        let live = model.joints.len() - frozen.len();
        assert_eq!(merged.robot.joints.len(), live);
        assert_eq!(merged.robot.links.len(), live + 1);
        assert!(
            merged
                .robot
                .joints
                .iter()
                .all(|j| j.joint_type == urdf_rs::JointType::Revolute)
        );
        // Every original link sits where it did at the stance, through its host.
        let before = link_frames(&model.urdf, &stance);
        let after = link_frames(&merged.robot, &stance);
        for h in &merged.hosts {
            let host = &merged.robot.links[h.host].name;
            let p = after[host] * h.offset;
            let q = before[&h.link];
            assert!(
                (p.translation.vector - q.translation.vector).norm() < 1e-9,
                "{}: link {} moved",
                name,
                h.link
            );
            assert!(p.rotation.angle_to(&q.rotation) < 1e-9);
        }
        // The same collision shapes at the same places.
        let shapes = |r: &urdf_rs::Robot, frames: &BTreeMap<String, Isometry3<f64>>| {
            let mut v: Vec<[f64; 3]> = r
                .links
                .iter()
                .flat_map(|l| {
                    l.collision.iter().map(|c| {
                        (frames[&l.name] * pose_to_iso(&c.origin))
                            .translation
                            .vector
                    })
                })
                .map(|t| [t.x, t.y, t.z])
                .collect();
            v.sort_by(|a, b| a.partial_cmp(b).unwrap());
            v
        };
        let (sa, sb) = (shapes(&model.urdf, &before), shapes(&merged.robot, &after));
        assert_eq!(sa.len(), sb.len());
        for (a, b) in sa.iter().zip(&sb) {
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-9);
            }
        }
        assert_eq!(
            merged.collision_sources.iter().map(Vec::len).sum::<usize>(),
            sa.len()
        );
        // The same rigid body: mass, centre of mass, inertia.
        let (ma, mb) = (
            whole_body(&model.urdf, &stance),
            whole_body(&merged.robot, &stance),
        );
        assert!((ma.mass_kg - mb.mass_kg).abs() < 1e-9);
        assert!((ma.com - mb.com).norm() < 1e-9);
        assert!((ma.inertia - mb.inertia).norm() < 1e-9);
    }

    #[test]
    fn merging_keeps_the_rigid_body() {
        check_robot("g1");
        check_robot("k1");
    }

    #[test]
    fn only_revolute_urdf_joints_freeze() {
        let model = RobotModel::load("g1").unwrap();
        for name in ["nope", "head_mount"] {
            let frozen = BTreeMap::from([(name.to_string(), 0.0)]);
            assert!(matches!(
                merge_rigid_links(&model.urdf, &frozen),
                Err(ArenaError::Robot(_))
            ));
        }
        // Nothing frozen: only the fixed links (head, paddle) merge.
        let merged = merge_rigid_links(&model.urdf, &BTreeMap::new()).unwrap();
        assert_eq!(merged.robot.joints.len(), model.joints.len());
        let paddle = merged.host_of("paddle").unwrap();
        assert_eq!(merged.robot.links[paddle.host].name, "right_wrist_yaw_link");
        assert!((paddle.offset.translation.vector.z + 0.2).abs() < 1e-12);
    }
}
