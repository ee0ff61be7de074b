//! Robot descriptions: a URDF plus a small spec TOML that names the links and joint groups the
//! arena needs (base, paddle, arm chains), the stance pose and the PD gains.
//!
//! The arena is robot-agnostic: any URDF whose movable joints are revolute, whose root is the
//! named base link, and which has a paddle link can play. Two robots ship built in (`g1`, `k1`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The URDF parser, re-exported so players read the same parsed robot.
pub use rapier3d_urdf::urdf_rs;
use serde::{Deserialize, Serialize};

use crate::config::{BaseMode, RobotConfig};
use crate::error::ArenaError;
use crate::freeze::{MergedUrdf, merge_rigid_links};

/// A PD gain rule: the first rule whose `pattern` is a substring of a joint's name applies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainRule {
    /// Substring of joint names ("" matches every joint).
    pub pattern: String,
    /// Stiffness (N m/rad).
    pub kp: f64,
    /// Damping (N m s/rad).
    pub kd: f64,
}

/// The spec TOML beside a URDF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// Robot name, recorded with matches.
    pub name: String,
    /// URDF file, relative to the spec file.
    pub urdf: String,
    /// The root link (the pelvis that rides the carriage).
    pub base_link: String,
    /// The link whose collider is the paddle blade: a disc whose face normal is the link's +x.
    pub paddle_link: String,
    /// Blade radius (m).
    pub paddle_radius_m: f64,
    /// Blade half thickness (m).
    pub paddle_half_thickness_m: f64,
    /// Pelvis height in carriage mode (m).
    pub carriage_height_m: f64,
    /// Pelvis height at the start in floating mode (m).
    pub standing_height_m: f64,
    /// The foot links, left then right: in floating mode the only links that may touch the
    /// floor. A humanoid any other link of which touches the floor has fallen.
    pub foot_links: [String; 2],
    /// Pelvis height (m above the floor) below which a floating humanoid has fallen: lower
    /// than any crouch the controllers use, above the pelvis of a humanoid on its knees.
    pub fall_pelvis_height_m: f64,
    /// Waist joints, base to torso.
    pub waist: Vec<String>,
    /// Right-arm joints, shoulder to wrist (the paddle arm).
    pub right_arm: Vec<String>,
    /// Left-arm joints.
    pub left_arm: Vec<String>,
    /// Joints held at their stance angle in carriage mode (`robot.freeze_joints`): the legs
    /// (the carriage carries the pelvis), the free arm and the head. Their links merge into the
    /// body that carries them (`arena::freeze`), so rapier simulates only the body that plays:
    /// its multibody cost grows with links x dofs^2. Actions for them are accepted and ignored;
    /// observations report the stance angle and zero velocity, and `Observation::joint_live`
    /// says which joints move.
    #[serde(default)]
    pub frozen_joints: Vec<String>,
    /// Stance angle per joint; joints not named stand at 0.
    pub stance: BTreeMap<String, f64>,
    /// PD gain rules.
    pub gains: Vec<GainRule>,
}

/// One actuated (revolute) joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// URDF joint name.
    pub name: String,
    /// Child link name.
    pub child_link: String,
    /// Lower position limit (rad).
    pub lower: f64,
    /// Upper position limit (rad).
    pub upper: f64,
    /// Effort limit (N m), enforced on the PD torque.
    pub effort: f64,
    /// Velocity limit (rad/s), enforced after every physics step.
    pub velocity: f64,
    /// PD stiffness (N m/rad).
    pub kp: f64,
    /// PD damping (N m s/rad).
    pub kd: f64,
    /// Stance angle (rad).
    pub stance: f64,
}

/// A loaded, validated robot.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The spec.
    pub spec: RobotSpec,
    /// The URDF text (kept so each arena builds its own rapier bodies from it).
    pub urdf_text: String,
    /// The parsed URDF.
    pub urdf: urdf_rs::Robot,
    /// Actuated joints, in URDF order: the order of every joint vector in observations/actions.
    pub joints: Vec<JointInfo>,
    /// Indices into `joints` of the right arm (shoulder to wrist).
    pub right_arm: Vec<usize>,
    /// Indices into `joints` of the waist.
    pub waist: Vec<usize>,
    /// Indices into `joints` of the left arm.
    pub left_arm: Vec<usize>,
    /// Where meshes would be looked up (primitive shapes only are used).
    pub dir: PathBuf,
    /// The URDF with its fixed links (head, paddle) merged into their parents: what floating
    /// mode and carriage mode without freezing simulate.
    pub merged_fixed: MergedUrdf,
    /// The URDF with `frozen_joints` held at the stance and merged too: carriage mode.
    pub merged_frozen: MergedUrdf,
    /// The URDF with the free arm (`left_arm`) held at the stance and merged: floating mode
    /// with `robot.freeze_free_arm`.
    pub merged_free_arm: MergedUrdf,
}

const G1_SPEC: &str = include_str!("../robots/g1.toml");
const G1_URDF: &str = include_str!("../robots/g1.urdf");
const K1_SPEC: &str = include_str!("../robots/k1.toml");
const K1_URDF: &str = include_str!("../robots/k1.urdf");

/// The names of the built-in robots.
pub const BUILTIN_ROBOTS: [&str; 2] = ["g1", "k1"];

/// Refuses a spec whose base or paddle link is not a URDF link, whose base link is not the
/// root, or whose paddle and body sizes are not positive.
fn check_links_and_sizes(spec: &RobotSpec, urdf: &urdf_rs::Robot) -> Result<(), ArenaError> {
    let link_names: Vec<&str> = urdf.links.iter().map(|l| l.name.as_str()).collect();
    for (what, link) in [
        ("base_link", &spec.base_link),
        ("paddle_link", &spec.paddle_link),
        ("foot_links[0]", &spec.foot_links[0]),
        ("foot_links[1]", &spec.foot_links[1]),
    ] {
        if !link_names.contains(&link.as_str()) {
            return Err(ArenaError::Robot(format!(
                "{what} '{link}' is not a URDF link"
            )));
        }
    }
    if urdf.joints.iter().any(|j| j.child.link == spec.base_link) {
        return Err(ArenaError::Robot(format!(
            "base_link '{}' must be the URDF root",
            spec.base_link
        )));
    }
    for (what, v) in [
        ("paddle_radius_m", spec.paddle_radius_m),
        ("paddle_half_thickness_m", spec.paddle_half_thickness_m),
        ("carriage_height_m", spec.carriage_height_m),
        ("standing_height_m", spec.standing_height_m),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(ArenaError::Robot(format!("{what} must be > 0, got {v}")));
        }
    }
    let fall = spec.fall_pelvis_height_m;
    if !(fall.is_finite() && fall > 0.0 && fall < spec.standing_height_m) {
        return Err(ArenaError::Robot(format!(
            "fall_pelvis_height_m must be in (0, standing_height_m = {}), got {fall}",
            spec.standing_height_m
        )));
    }
    if spec.foot_links[0] == spec.foot_links[1]
        || spec
            .foot_links
            .iter()
            .any(|f| f == &spec.paddle_link || f == &spec.base_link)
    {
        return Err(ArenaError::Robot(
            "foot_links must name two different links, neither the paddle nor the base".into(),
        ));
    }
    Ok(())
}

/// The URDF's revolute joints with their limits, the spec's gains and stance; refuses another
/// joint type, missing or empty limits, a joint no gain rule matches, a stance outside the
/// limits and a stance naming an unknown joint.
fn actuated_joints(spec: &RobotSpec, urdf: &urdf_rs::Robot) -> Result<Vec<JointInfo>, ArenaError> {
    let mut joints = Vec::new();
    for j in &urdf.joints {
        match j.joint_type {
            urdf_rs::JointType::Fixed => continue,
            urdf_rs::JointType::Revolute => {}
            ref other => {
                return Err(ArenaError::Robot(format!(
                    "joint '{}' is {other:?}: only revolute and fixed joints are supported",
                    j.name
                )));
            }
        }
        let (lower, upper) = (j.limit.lower, j.limit.upper);
        if !(lower.is_finite() && upper.is_finite() && lower < upper) {
            return Err(ArenaError::Robot(format!(
                "joint '{}' has no valid limits",
                j.name
            )));
        }
        if !(j.limit.effort > 0.0 && j.limit.velocity > 0.0) {
            return Err(ArenaError::Robot(format!(
                "joint '{}' needs positive effort and velocity limits",
                j.name
            )));
        }
        let gain = spec
            .gains
            .iter()
            .find(|g| j.name.contains(&g.pattern))
            .ok_or_else(|| ArenaError::Robot(format!("no gain rule matches joint '{}'", j.name)))?;
        let stance = spec.stance.get(&j.name).copied().unwrap_or(0.0);
        if stance < lower || stance > upper {
            return Err(ArenaError::Robot(format!(
                "stance {stance} of '{}' is outside [{lower}, {upper}]",
                j.name
            )));
        }
        joints.push(JointInfo {
            name: j.name.clone(),
            child_link: j.child.link.clone(),
            lower,
            upper,
            effort: j.limit.effort,
            velocity: j.limit.velocity,
            kp: gain.kp,
            kd: gain.kd,
            stance,
        });
    }
    for name in spec.stance.keys() {
        if !joints.iter().any(|j| &j.name == name) {
            return Err(ArenaError::Robot(format!(
                "stance names unknown joint '{name}'"
            )));
        }
    }
    Ok(joints)
}

/// Refuses a paddle link that does not hang below the base link, a paddle chain longer than
/// the IK supports, and a frozen paddle-arm joint.
fn check_paddle_chain(spec: &RobotSpec, urdf: &urdf_rs::Robot) -> Result<(), ArenaError> {
    let mut chain = 0;
    let mut link = spec.paddle_link.as_str();
    while let Some(j) = urdf.joints.iter().find(|j| j.child.link == link) {
        chain += usize::from(j.joint_type == urdf_rs::JointType::Revolute);
        link = &j.parent.link;
    }
    if link != spec.base_link {
        return Err(ArenaError::Robot(format!(
            "the paddle link '{}' does not hang below base_link '{}'",
            spec.paddle_link, spec.base_link
        )));
    }
    if chain > crate::kinematics::CHAIN_JOINTS_MAX {
        return Err(ArenaError::Robot(format!(
            "the paddle chain has {chain} joints; at most {} are supported",
            crate::kinematics::CHAIN_JOINTS_MAX
        )));
    }
    if spec
        .frozen_joints
        .iter()
        .any(|n| spec.right_arm.contains(n))
    {
        return Err(ArenaError::Robot(
            "frozen_joints must not name a paddle-arm joint".into(),
        ));
    }
    Ok(())
}

impl RobotModel {
    /// A built-in robot (`g1`, `k1`) or a spec TOML path.
    pub fn load(name_or_path: &str) -> Result<Self, ArenaError> {
        match name_or_path {
            "g1" => Self::from_parts(G1_SPEC, G1_URDF, Path::new(".")),
            "k1" => Self::from_parts(K1_SPEC, K1_URDF, Path::new(".")),
            path => {
                let spec_path = Path::new(path);
                let spec_text = std::fs::read_to_string(spec_path).map_err(|e| {
                    ArenaError::Robot(format!(
                        "'{path}' is neither a built-in robot ({}) nor a readable spec file: {e}",
                        BUILTIN_ROBOTS.join(", ")
                    ))
                })?;
                let spec: RobotSpec = toml::from_str(&spec_text)
                    .map_err(|e| ArenaError::Robot(format!("{path}: {e}")))?;
                let dir = spec_path.parent().unwrap_or(Path::new(".")).to_path_buf();
                let urdf_path = dir.join(&spec.urdf);
                let urdf_text = std::fs::read_to_string(&urdf_path).map_err(|e| {
                    ArenaError::Robot(format!("cannot read URDF {}: {e}", urdf_path.display()))
                })?;
                Self::from_parts(&spec_text, &urdf_text, &dir)
            }
        }
    }

    /// Builds a model from a spec TOML and URDF text.
    pub fn from_parts(spec_text: &str, urdf_text: &str, dir: &Path) -> Result<Self, ArenaError> {
        let spec: RobotSpec =
            toml::from_str(spec_text).map_err(|e| ArenaError::Robot(format!("spec: {e}")))?;
        let urdf = urdf_rs::read_from_string(urdf_text)
            .map_err(|e| ArenaError::Robot(format!("URDF: {e}")))?;
        check_links_and_sizes(&spec, &urdf)?;
        let joints = actuated_joints(&spec, &urdf)?;
        let index = |group: &[String], what: &str| -> Result<Vec<usize>, ArenaError> {
            group
                .iter()
                .map(|n| {
                    joints.iter().position(|j| &j.name == n).ok_or_else(|| {
                        ArenaError::Robot(format!("{what} names unknown joint '{n}'"))
                    })
                })
                .collect()
        };
        index(&spec.frozen_joints, "frozen_joints")?;
        check_paddle_chain(&spec, &urdf)?;
        let stance_of = |n: &String| joints.iter().find(|j| &j.name == n).map(|j| j.stance);
        let frozen: BTreeMap<String, f64> = spec
            .frozen_joints
            .iter()
            .filter_map(|n| Some((n.clone(), stance_of(n)?)))
            .collect();
        let merged_fixed = merge_rigid_links(&urdf, &BTreeMap::new())?;
        let merged_frozen = merge_rigid_links(&urdf, &frozen)?;
        let free_arm: BTreeMap<String, f64> = spec
            .left_arm
            .iter()
            .filter_map(|n| Some((n.clone(), stance_of(n)?)))
            .collect();
        let merged_free_arm = merge_rigid_links(&urdf, &free_arm)?;
        let right_arm = index(&spec.right_arm, "right_arm")?;
        let left_arm = index(&spec.left_arm, "left_arm")?;
        let waist = index(&spec.waist, "waist")?;
        if right_arm.is_empty() {
            return Err(ArenaError::Robot(
                "right_arm must name the paddle arm's joints".into(),
            ));
        }
        Ok(Self {
            spec,
            urdf_text: urdf_text.to_string(),
            urdf,
            joints,
            right_arm,
            waist,
            left_arm,
            dir: dir.to_path_buf(),
            merged_fixed,
            merged_frozen,
            merged_free_arm,
        })
    }

    /// Number of actuated joints.
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// Each joint's lower and upper limit (rad), robot order.
    pub fn joint_limits(&self) -> (Vec<f64>, Vec<f64>) {
        self.joints.iter().map(|j| (j.lower, j.upper)).unzip()
    }

    /// The stance pose, one angle per joint.
    pub fn stance(&self) -> Vec<f32> {
        self.joints.iter().map(|j| j.stance as f32).collect()
    }

    /// The joints held at their stance under this robot config: `frozen_joints` in carriage
    /// mode with `freeze_joints`, the free arm (`left_arm`) in floating mode with
    /// `freeze_free_arm`, else none.
    pub fn frozen_names(&self, rc: &RobotConfig) -> &[String] {
        match rc.base_mode {
            BaseMode::Carriage if rc.freeze_joints => &self.spec.frozen_joints,
            BaseMode::Floating if rc.freeze_free_arm => &self.spec.left_arm,
            _ => &[],
        }
    }

    /// The joints held fixed under this robot config, with their angles (rad).
    pub fn frozen_angles(&self, rc: &RobotConfig) -> BTreeMap<String, f64> {
        let names = self.frozen_names(rc);
        self.joints
            .iter()
            .filter(|j| names.contains(&j.name))
            .map(|j| (j.name.clone(), j.stance))
            .collect()
    }

    /// Per joint (robot order): whether it is simulated under this robot config.
    pub fn live_joints(&self, rc: &RobotConfig) -> Vec<bool> {
        let names = self.frozen_names(rc);
        self.joints
            .iter()
            .map(|j| !names.contains(&j.name))
            .collect()
    }

    /// The URDF rapier builds under this robot config.
    pub fn merged(&self, rc: &RobotConfig) -> Result<&MergedUrdf, ArenaError> {
        Ok(match rc.base_mode {
            BaseMode::Carriage if rc.freeze_joints => &self.merged_frozen,
            BaseMode::Floating if rc.freeze_free_arm => &self.merged_free_arm,
            _ => &self.merged_fixed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_robots_have_their_dof() {
        assert_eq!(RobotModel::load("g1").unwrap().num_joints(), 29);
        assert_eq!(RobotModel::load("k1").unwrap().num_joints(), 22);
    }

    #[test]
    fn bad_descriptions_are_errors() {
        let spec = G1_SPEC;
        for (s, u) in [
            (spec, "<robot name=\"x\"><link name=\"a\"/>"),
            (
                spec.replace("paddle_link = \"paddle\"", "paddle_link = \"nope\"")
                    .as_str(),
                G1_URDF,
            ),
            (
                spec.replace("right_elbow_joint = 1.3", "right_elbow_joint = 9.0")
                    .as_str(),
                G1_URDF,
            ),
            ("name = 1", G1_URDF),
            (
                spec,
                G1_URDF
                    .replace("type=\"revolute\"", "type=\"prismatic\"")
                    .as_str(),
            ),
        ] {
            assert!(matches!(
                RobotModel::from_parts(s, u, Path::new(".")),
                Err(ArenaError::Robot(_))
            ));
        }
        assert!(RobotModel::load("/nonexistent/robot.toml").is_err());
    }
}
