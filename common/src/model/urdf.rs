//! Loading a serial arm from URDF (parsed by the `urdf-rs` crate) into the joint models and
//! body inertias that [`crate::model::arm3d::Arm3d`] evaluates.
//!
//! What is accepted, and what was chosen where URDF leaves room:
//! - The links must form one tree (one root link, every other link the child of exactly one
//!   joint). The arm is the path from the root to the tip link: the one named, or, when none
//!   is named, the tree's only leaf. Every joint off that path must be `fixed`: fixed subtrees
//!   (sensor frames, `tool0`, a base's inertia link) are rigid parts of the link they hang
//!   from, and a moving joint off the path is a branch, which a serial arm cannot have.
//! - Moving joints: `revolute`, `continuous`, `prismatic`, at most [`MAX_DOF`]; `floating`,
//!   `planar`, `spherical` and `mimic` joints are rejected.
//! - Fixed joints are merged: each link belongs to the *body* of the last moving joint above
//!   it (or to the fixed base), its inertia is moved into that body's frame (rotated, then
//!   shifted by the parallel-axis theorem, [`SpatialInertia`]) and added, and fixed origins
//!   are folded into the next moving joint's origin. Body `k`'s frame is the child link frame
//!   of moving joint `k` (the URDF joint frame), where the joint axis is given.
//! - Inertias: a link's mass must be finite and positive, and its inertia tensor (about the
//!   centre of mass, in the `<inertial><origin>` frame) positive definite, with principal
//!   moments `A, B, C` that satisfy the triangle inequalities `A + B >= C` (each order; a
//!   rigid body's do, and MuJoCo's compiler refuses a file whose do not; a relative `1e-12` of
//!   the trace is allowed for the rounding of the eigenvalues, so that a thin plate's `A + B =
//!   C` passes); a link with no `<inertial>` (mass 0 and a zero tensor) is a frame-only link
//!   and contributes nothing. Every moving body, with what is merged into it, must have
//!   positive mass; then the mass matrix is positive definite at every configuration. The
//!   base's own mass is kept only for information.
//! - Joint dynamics: a moving joint's `<dynamics damping=".." friction=".."/>` (both optional,
//!   finite and `>= 0`) is its viscous friction (N m s/rad, N s/m) and Coulomb friction (N m,
//!   N), kept in [`JointModel`] for the model's drives ([`crate::model::Drives`]).
//! - Limits: `effort` is required (finite, positive: N m, or N for prismatic), since the
//!   time-optimal problem needs the actuator box; a joint without `<limit>` is an error.
//!   `velocity` (rad/s or m/s) is kept when finite; it is `None` when URDF 1.2 omits it
//!   (infinite). `acceleration` is not standard URDF 1.0; URDF 1.2's is read, otherwise `None`;
//!   both are for a config to fill later. Position limits: `lower < upper` for revolute and
//!   prismatic joints, `-inf .. inf` for continuous ones.
//!
//! Errors name the joint or link and what was wrong ([`UrdfLoadError`]); no input panics.

use super::coeffs::MAX_DOF;
use super::spatial::{Mat3, Pose, SpatialInertia, Vec3};
use std::collections::{HashMap, HashSet};

mod error;
pub use error::UrdfLoadError;

/// What a moving joint does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

/// A moving joint's limits (SI units: rad, rad/s, rad/s^2 and N m; m, m/s, m/s^2 and N for a
/// prismatic joint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lowest position (`-inf` for a continuous joint).
    pub lower: f64,
    /// Highest position (`inf` for a continuous joint).
    pub upper: f64,
    /// Largest actuator torque or force magnitude; the box is `-effort ..= effort`.
    pub effort: f64,
    /// Largest speed, when known.
    pub velocity: Option<f64>,
    /// Largest acceleration, when known (not in URDF 1.0: a config fills it).
    pub acceleration: Option<f64>,
}

/// One moving joint of the chain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointModel {
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Unit axis in the joint (child body) frame.
    pub axis: Vec3,
    /// The joint frame at `q = 0` in the parent body's frame (fixed joints folded in).
    pub origin: Pose,
    /// Limits.
    pub limits: JointLimits,
    /// Viscous friction from `<dynamics damping>`, N m s/rad (N s/m; 0 without it).
    pub damping: f64,
    /// Coulomb friction from `<dynamics friction>`, N m (N; 0 without it).
    pub friction: f64,
}

/// The chain found in a URDF: what [`crate::model::arm3d::Arm3d`] is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainSpec {
    /// The robot's name.
    pub name: String,
    /// Root (base) link.
    pub root: String,
    /// Tip link.
    pub tip: String,
    /// Names of the moving joints, base to tip.
    pub joint_names: Vec<String>,
    /// The child link of each moving joint (the link whose frame is the body frame).
    pub body_links: Vec<String>,
    /// The moving joints, base to tip.
    pub joints: Vec<JointModel>,
    /// Each body's inertia in its own frame, fixed children merged in.
    pub inertias: Vec<SpatialInertia>,
    /// The fixed base's merged inertia (no effect on the dynamics).
    pub base_inertia: SpatialInertia,
    /// The tip link's frame in the last body's frame.
    pub tip_pose: Pose,
}

type Result<T> = std::result::Result<T, UrdfLoadError>;

fn kind_name(k: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType as J;
    match k {
        J::Revolute => "revolute",
        J::Continuous => "continuous",
        J::Prismatic => "prismatic",
        J::Fixed => "fixed",
        J::Floating => "floating",
        J::Planar => "planar",
        J::Spherical => "spherical",
    }
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn origin_pose(p: &urdf_rs::Pose, owner: &'static str, name: &str) -> Result<Pose> {
    if !finite3(&p.xyz) || !finite3(&p.rpy) {
        return Err(UrdfLoadError::NonFinite {
            owner,
            name: name.to_owned(),
            what: "origin",
        });
    }
    Ok(Pose::from_xyz_rpy(p.xyz.0, p.rpy.0))
}

/// A link's mass (kg), centre of mass (m) and inertia about it (kg m^2) in the link's frame;
/// `None` for a frame-only link.
fn link_inertia(link: &urdf_rs::Link) -> Result<Option<(f64, Vec3, Mat3)>> {
    let inl = &link.inertial;
    let i = &inl.inertia;
    let ic = Mat3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let mass = inl.mass.value;
    if !ic.iter().all(|x| x.is_finite()) {
        return Err(UrdfLoadError::NonFinite {
            owner: "link",
            name: link.name.clone(),
            what: "inertia",
        });
    }
    if !(mass >= 0.0 && mass.is_finite()) || (mass == 0.0 && ic != Mat3::zeros()) {
        return Err(UrdfLoadError::BadMass {
            link: link.name.clone(),
            mass,
        });
    }
    if mass == 0.0 {
        return Ok(None);
    }
    let moments = ic.symmetric_eigenvalues();
    let min_eigenvalue = moments.min();
    // The tensor is finite (checked above), so its eigenvalues are.
    if min_eigenvalue <= 0.0 {
        return Err(UrdfLoadError::InertiaNotPositiveDefinite {
            link: link.name.clone(),
            min_eigenvalue,
        });
    }
    let (a, b, c) = (moments[0], moments[1], moments[2]);
    let slack = 1e-12 * (a + b + c);
    for (x, y, z) in [(a, b, c), (b, c, a), (c, a, b)] {
        if x + y < z - slack {
            return Err(UrdfLoadError::InertiaTriangle {
                link: link.name.clone(),
                moments: [a, b, c],
            });
        }
    }
    let o = origin_pose(&inl.origin, "link", &link.name)?;
    Ok(Some((mass, o.pos, o.rot * ic * o.rot.transpose())))
}

fn limits(j: &urdf_rs::Joint, kind: JointKind) -> Result<JointLimits> {
    let l = &j.limit;
    let kname = kind_name(&j.joint_type);
    let bad = |what, value, why| UrdfLoadError::BadLimit {
        joint: j.name.clone(),
        what,
        value,
        why,
    };
    // Without <limit>, urdf-rs leaves its defaults: effort 0 and velocity 0.
    if l.effort == 0.0 && l.velocity == 0.0 {
        return Err(UrdfLoadError::MissingLimit {
            joint: j.name.clone(),
            kind: kname,
        });
    }
    if !(l.effort > 0.0 && l.effort.is_finite()) {
        return Err(bad("effort", l.effort, "must be finite and positive"));
    }
    let velocity = if l.velocity == f64::INFINITY {
        None
    } else if l.velocity > 0.0 && l.velocity.is_finite() {
        Some(l.velocity)
    } else {
        return Err(bad("velocity", l.velocity, "must be positive"));
    };
    let acceleration = if l.acceleration == f64::INFINITY {
        None
    } else if l.acceleration > 0.0 && l.acceleration.is_finite() {
        Some(l.acceleration)
    } else {
        return Err(bad("acceleration", l.acceleration, "must be positive"));
    };
    let (lower, upper) = match kind {
        JointKind::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => {
            if l.lower.is_nan() || l.upper.is_nan() || l.lower >= l.upper {
                return Err(bad(
                    "lower position",
                    l.lower,
                    "must be below the upper position limit",
                ));
            }
            (l.lower, l.upper)
        }
    };
    Ok(JointLimits {
        lower,
        upper,
        effort: l.effort,
        velocity,
        acceleration,
    })
}

/// The links and joints of a robot as a tree: each link's index by name, the joint above
/// each link, the joints below it, and each joint's `(parent, child)` links.
struct Tree<'a> {
    index: HashMap<&'a str, usize>,
    parent_joint: Vec<Option<usize>>,
    child_joints: Vec<Vec<usize>>,
    ends: Vec<(usize, usize)>,
}

/// Where each link sits once fixed joints are merged: its body (`None`: the base), its pose
/// in that body's frame, and the model of each moving joint.
struct Placement {
    body: Vec<Option<usize>>,
    in_body: Vec<Pose>,
    models: Vec<Option<JointModel>>,
}

/// Each link's index by name; a name used twice is an error.
fn index_links(links: &[urdf_rs::Link]) -> Result<HashMap<&str, usize>> {
    let mut index: HashMap<&str, usize> = HashMap::new();
    for (i, l) in links.iter().enumerate() {
        if index.insert(l.name.as_str(), i).is_some() {
            return Err(UrdfLoadError::DuplicateLink {
                link: l.name.clone(),
            });
        }
    }
    Ok(index)
}

/// Connects the links by the joints: unique joint names, known links, one parent per link.
fn link_tree<'a>(links: &'a [urdf_rs::Link], joints: &[urdf_rs::Joint]) -> Result<Tree<'a>> {
    let index = index_links(links)?;
    let mut joint_names: HashSet<&str> = HashSet::new();
    let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
    let mut ends = Vec::with_capacity(joints.len());
    for (ji, j) in joints.iter().enumerate() {
        if !joint_names.insert(j.name.as_str()) {
            return Err(UrdfLoadError::DuplicateJoint {
                joint: j.name.clone(),
            });
        }
        let find = |role, name: &str| {
            index
                .get(name)
                .copied()
                .ok_or_else(|| UrdfLoadError::UnknownLink {
                    joint: j.name.clone(),
                    role,
                    link: name.to_owned(),
                })
        };
        let p = find("parent", &j.parent.link)?;
        let c = find("child", &j.child.link)?;
        if let Some(first) = parent_joint[c] {
            return Err(UrdfLoadError::MultipleParents {
                link: links[c].name.clone(),
                first: joints[first].name.clone(),
                second: j.name.clone(),
            });
        }
        parent_joint[c] = Some(ji);
        child_joints[p].push(ji);
        ends.push((p, c));
    }
    Ok(Tree {
        index,
        parent_joint,
        child_joints,
        ends,
    })
}

/// The tree's only link without a parent joint.
fn find_root(links: &[urdf_rs::Link], tree: &Tree) -> Result<usize> {
    let roots: Vec<usize> = (0..links.len())
        .filter(|&i| tree.parent_joint[i].is_none())
        .collect();
    match roots.as_slice() {
        [] => Err(UrdfLoadError::NoRoot),
        [r] => Ok(*r),
        _ => Err(UrdfLoadError::MultipleRoots {
            links: roots.iter().map(|&i| links[i].name.clone()).collect(),
        }),
    }
}

/// The links in depth-first order from the root (parents before children); a link not
/// reached from the root is an error.
fn depth_first_order(links: &[urdf_rs::Link], tree: &Tree, root: usize) -> Result<Vec<usize>> {
    let mut order = Vec::with_capacity(links.len());
    let mut seen = vec![false; links.len()];
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        seen[l] = true;
        order.push(l);
        stack.extend(tree.child_joints[l].iter().map(|&j| tree.ends[j].1));
    }
    if let Some(l) = (0..links.len()).find(|&l| !seen[l]) {
        return Err(UrdfLoadError::Loop {
            link: links[l].name.clone(),
            root: links[root].name.clone(),
        });
    }
    Ok(order)
}

/// The tip link: the one named, or, when none is, the tree's only leaf.
fn find_tip(links: &[urdf_rs::Link], tree: &Tree, tip: Option<&str>) -> Result<usize> {
    match tip {
        Some(name) => tree
            .index
            .get(name)
            .copied()
            .ok_or_else(|| UrdfLoadError::UnknownTip {
                link: name.to_owned(),
            }),
        None => {
            let leaves: Vec<usize> = (0..links.len())
                .filter(|&l| tree.child_joints[l].is_empty())
                .collect();
            match leaves.as_slice() {
                [l] => Ok(*l),
                _ => Err(UrdfLoadError::AmbiguousTip {
                    leaves: leaves.iter().map(|&l| links[l].name.clone()).collect(),
                }),
            }
        }
    }
}

/// The joints from the root down to `tip`.
fn path_to(tree: &Tree, tip: usize) -> Vec<usize> {
    let mut path = Vec::new();
    let mut l = tip;
    while let Some(j) = tree.parent_joint[l] {
        path.push(j);
        l = tree.ends[j].0;
    }
    path.reverse();
    path
}

/// Refuses unsupported joint kinds, moving joints off the path (branches) and mimic joints.
fn check_joints(
    robot: &urdf_rs::Robot,
    tree: &Tree,
    path: &[usize],
    root_name: &str,
    tip_name: &str,
) -> Result<()> {
    let (links, joints) = (&robot.links, &robot.joints);
    let mut on_path = vec![false; joints.len()];
    for &j in path {
        on_path[j] = true;
    }
    for (ji, j) in joints.iter().enumerate() {
        use urdf_rs::JointType as J;
        match j.joint_type {
            J::Floating | J::Planar | J::Spherical => {
                return Err(UrdfLoadError::UnsupportedJoint {
                    joint: j.name.clone(),
                    kind: kind_name(&j.joint_type),
                });
            }
            J::Fixed => {}
            _ if !on_path[ji] => {
                return Err(UrdfLoadError::Branch {
                    joint: j.name.clone(),
                    link: links[tree.ends[ji].0].name.clone(),
                    root: root_name.to_owned(),
                    tip: tip_name.to_owned(),
                });
            }
            _ if j.mimic.is_some() => {
                return Err(UrdfLoadError::Mimic {
                    joint: j.name.clone(),
                });
            }
            _ => {}
        }
    }
    Ok(())
}

/// The moving joints of the path, base to tip: at least one, at most [`MAX_DOF`].
fn moving_joints(
    joints: &[urdf_rs::Joint],
    path: &[usize],
    root_name: &str,
    tip_name: &str,
) -> Result<Vec<usize>> {
    let moving: Vec<usize> = path
        .iter()
        .copied()
        .filter(|&j| joints[j].joint_type != urdf_rs::JointType::Fixed)
        .collect();
    if moving.is_empty() {
        return Err(UrdfLoadError::NoMovingJoint {
            root: root_name.to_owned(),
            tip: tip_name.to_owned(),
        });
    }
    if moving.len() > MAX_DOF {
        return Err(UrdfLoadError::TooManyJoints {
            count: moving.len(),
            max: MAX_DOF,
        });
    }
    Ok(moving)
}

/// The model of moving joint `j` whose frame is `origin` in its parent body's frame.
fn joint_model(j: &urdf_rs::Joint, origin: Pose) -> Result<JointModel> {
    let kind = match j.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        _ => JointKind::Continuous,
    };
    let a = Vec3::from(j.axis.xyz.0);
    if !finite3(&j.axis.xyz.0) {
        return Err(UrdfLoadError::NonFinite {
            owner: "joint",
            name: j.name.clone(),
            what: "axis",
        });
    }
    if a.norm() < 1e-9 {
        return Err(UrdfLoadError::ZeroAxis {
            joint: j.name.clone(),
        });
    }
    let (damping, friction) = match &j.dynamics {
        Some(d) => (d.damping, d.friction),
        None => (0.0, 0.0),
    };
    for (what, value) in [("damping", damping), ("friction", friction)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(UrdfLoadError::BadDynamics {
                joint: j.name.clone(),
                what,
                value,
            });
        }
    }
    Ok(JointModel {
        kind,
        axis: a / a.norm(),
        origin,
        limits: limits(j, kind)?,
        damping,
        friction,
    })
}

/// Each link's body and pose in it, parents first, folding fixed joints' origins into the
/// next moving joint's; and the moving joints' models.
fn place_links(
    robot: &urdf_rs::Robot,
    tree: &Tree,
    order: &[usize],
    moving: &[usize],
) -> Result<Placement> {
    let (links, joints) = (&robot.links, &robot.joints);
    let mut moving_index = vec![None; joints.len()];
    for (k, &j) in moving.iter().enumerate() {
        moving_index[j] = Some(k);
    }
    // Each link's body (None: the base) and pose in that body's frame, parents first.
    let n = moving.len();
    let mut body: Vec<Option<usize>> = vec![None; links.len()];
    let mut in_body = vec![Pose::IDENTITY; links.len()];
    let mut models: Vec<Option<JointModel>> = vec![None; n];
    for &l in order {
        let Some(ji) = tree.parent_joint[l] else {
            continue;
        };
        let j = &joints[ji];
        let p = tree.ends[ji].0;
        let origin = in_body[p].compose(&origin_pose(&j.origin, "joint", &j.name)?);
        match moving_index[ji] {
            None => {
                body[l] = body[p];
                in_body[l] = origin;
            }
            Some(k) => {
                body[l] = Some(k);
                in_body[l] = Pose::IDENTITY;
                models[k] = Some(joint_model(j, origin)?);
            }
        }
    }
    Ok(Placement {
        body,
        in_body,
        models,
    })
}

/// Every link's inertia moved into its body's frame and added up: the `n` moving bodies'
/// and the base's.
fn merge_inertias(
    links: &[urdf_rs::Link],
    placement: &Placement,
    n: usize,
) -> Result<(Vec<SpatialInertia>, SpatialInertia)> {
    let mut inertias = vec![SpatialInertia::ZERO; n];
    let mut base_inertia = SpatialInertia::ZERO;
    for (l, link) in links.iter().enumerate() {
        let Some((mass, com, ic)) = link_inertia(link)? else {
            continue;
        };
        let pose = &placement.in_body[l];
        let moved = SpatialInertia::from_com(
            mass,
            &pose.point(&com),
            &(pose.rot * ic * pose.rot.transpose()),
        );
        match placement.body[l] {
            Some(k) => inertias[k] += moved,
            None => base_inertia += moved,
        }
    }
    Ok((inertias, base_inertia))
}

/// The moving joints' models and body links, base to tip; a massless body is an error.
fn body_joints(
    robot: &urdf_rs::Robot,
    tree: &Tree,
    moving: &[usize],
    inertias: &[SpatialInertia],
    placement: &Placement,
    root_name: &str,
) -> Result<(Vec<JointModel>, Vec<String>)> {
    let (links, joints) = (&robot.links, &robot.joints);
    let n = moving.len();
    let mut out_joints = Vec::with_capacity(n);
    let mut body_links = Vec::with_capacity(n);
    for (k, &j) in moving.iter().enumerate() {
        let child = &links[tree.ends[j].1].name;
        if inertias[k].mass <= 0.0 {
            return Err(UrdfLoadError::MasslessBody {
                joint: joints[j].name.clone(),
                link: child.clone(),
            });
        }
        // Every model was filled: the moving joints are all on the path, which `order` visits.
        let Some(m) = placement.models[k] else {
            return Err(UrdfLoadError::Loop {
                link: child.clone(),
                root: root_name.to_owned(),
            });
        };
        out_joints.push(m);
        body_links.push(child.clone());
    }
    Ok((out_joints, body_links))
}

/// The serial chain of `robot` from its root to `tip` (or its only leaf).
pub fn parse_chain(robot: &urdf_rs::Robot, tip: Option<&str>) -> Result<ChainSpec> {
    let links = &robot.links;
    let joints = &robot.joints;
    if links.is_empty() {
        return Err(UrdfLoadError::Empty);
    }
    let tree = link_tree(links, joints)?;
    let root = find_root(links, &tree)?;
    let order = depth_first_order(links, &tree, root)?;
    let tip = find_tip(links, &tree, tip)?;
    let (root_name, tip_name) = (links[root].name.clone(), links[tip].name.clone());
    let path = path_to(&tree, tip);
    check_joints(robot, &tree, &path, &root_name, &tip_name)?;
    let moving = moving_joints(joints, &path, &root_name, &tip_name)?;
    let placement = place_links(robot, &tree, &order, &moving)?;
    let (inertias, base_inertia) = merge_inertias(links, &placement, moving.len())?;
    let (out_joints, body_links) =
        body_joints(robot, &tree, &moving, &inertias, &placement, &root_name)?;
    Ok(ChainSpec {
        name: robot.name.clone(),
        root: root_name,
        tip: tip_name,
        joint_names: moving.iter().map(|&j| joints[j].name.clone()).collect(),
        body_links,
        joints: out_joints,
        inertias,
        base_inertia,
        // The tip's body is the last one: every moving joint lies on the path above the tip.
        tip_pose: placement.in_body[tip],
    })
}

/// Parses URDF text and finds its chain.
pub fn parse_chain_str(xml: &str, tip: Option<&str>) -> Result<ChainSpec> {
    let robot = urdf_rs::read_from_string(xml).map_err(|e| UrdfLoadError::Parse {
        message: e.to_string(),
    })?;
    parse_chain(&robot, tip)
}

#[cfg(test)]
mod tests;
