//! [`UrdfLoadError`]: why a URDF could not be loaded as a serial arm (a part of
//! [`crate::model::urdf`], in its own file to keep that one short).

/// Why a URDF could not be loaded as a serial arm.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfLoadError {
    /// The file could not be read.
    #[error("cannot read URDF file {path}: {message}")]
    Io { path: String, message: String },
    /// The XML is not a URDF robot.
    #[error("URDF does not parse: {message}")]
    Parse { message: String },
    /// No `<link>` at all.
    #[error("the URDF has no links")]
    Empty,
    /// Two links of one name.
    #[error("link `{link}` is defined twice")]
    DuplicateLink { link: String },
    /// Two joints of one name.
    #[error("joint `{joint}` is defined twice")]
    DuplicateJoint { joint: String },
    /// A joint names an undefined link.
    #[error("joint `{joint}` names {role} link `{link}`, which is not defined")]
    UnknownLink {
        joint: String,
        role: &'static str,
        link: String,
    },
    /// A link is the child of two joints: a closed loop.
    #[error(
        "link `{link}` is the child of two joints, `{first}` and `{second}` (a closed loop; \
         URDF describes trees)"
    )]
    MultipleParents {
        link: String,
        first: String,
        second: String,
    },
    /// Links that cannot be reached from the root: they hang in a loop.
    #[error("link `{link}` cannot be reached from the root link `{root}` (its joints form a loop)")]
    Loop { link: String, root: String },
    /// Every link is some joint's child.
    #[error("no root link: every link is a joint's child (the joints form a loop)")]
    NoRoot,
    /// More than one link without a parent.
    #[error("the links form {} trees, with roots {links:?}; an arm is one tree", links.len())]
    MultipleRoots { links: Vec<String> },
    /// The named tip link does not exist.
    #[error("tip link `{link}` is not defined")]
    UnknownTip { link: String },
    /// No tip named, and the tree has several leaves.
    #[error("the tree has {} leaf links ({leaves:?}): name the tip link", leaves.len())]
    AmbiguousTip { leaves: Vec<String> },
    /// A joint type a serial arm cannot have.
    #[error(
        "joint `{joint}` is {kind}; a serial arm has revolute, continuous, prismatic or fixed joints"
    )]
    UnsupportedJoint { joint: String, kind: &'static str },
    /// A mimic joint.
    #[error("joint `{joint}` mimics another joint; mimic joints are not supported")]
    Mimic { joint: String },
    /// A moving joint off the root-to-tip path.
    #[error(
        "moving joint `{joint}` branches off at link `{link}`, not on the path from `{root}` to \
         the tip `{tip}` (a serial arm has no branches)"
    )]
    Branch {
        joint: String,
        link: String,
        root: String,
        tip: String,
    },
    /// Only fixed joints between root and tip.
    #[error("the chain from `{root}` to `{tip}` has no moving joint")]
    NoMovingJoint { root: String, tip: String },
    /// More than [`MAX_DOF`](crate::model::MAX_DOF) moving joints.
    #[error("the chain has {count} moving joints; at most {max} are supported")]
    TooManyJoints { count: usize, max: usize },
    /// A NaN or infinite number where a finite one is needed.
    #[error("{owner} `{name}`: {what} is not finite")]
    NonFinite {
        owner: &'static str,
        name: String,
        what: &'static str,
    },
    /// A joint axis of zero length.
    #[error("joint `{joint}` has a zero axis")]
    ZeroAxis { joint: String },
    /// A negative or non-finite mass, or zero mass with a nonzero inertia.
    #[error(
        "link `{link}` has mass {mass} kg: a mass must be positive (or zero, with a zero \
         inertia, for a frame-only link)"
    )]
    BadMass { link: String, mass: f64 },
    /// An inertia tensor that is not positive definite.
    #[error(
        "link `{link}`: the inertia tensor is not positive definite (smallest eigenvalue \
         {min_eigenvalue} kg m^2)"
    )]
    InertiaNotPositiveDefinite { link: String, min_eigenvalue: f64 },
    /// Principal moments of inertia that no rigid body has.
    #[error(
        "link `{link}`: the principal moments of inertia {moments:?} kg m^2 violate the triangle \
         inequality (each two must add up to at least the third, as a rigid body's do)"
    )]
    InertiaTriangle { link: String, moments: [f64; 3] },
    /// A joint's `<dynamics>` value out of range.
    #[error("joint `{joint}`: <dynamics {what}> = {value} must be finite and >= 0")]
    BadDynamics {
        joint: String,
        what: &'static str,
        value: f64,
    },
    /// A moving body without mass.
    #[error("joint `{joint}` moves link `{link}`, which (with its fixed children) has no mass")]
    MasslessBody { joint: String, link: String },
    /// A moving joint without `<limit>`.
    #[error("{kind} joint `{joint}` has no <limit>: effort and velocity are required")]
    MissingLimit { joint: String, kind: &'static str },
    /// A limit out of range.
    #[error("joint `{joint}`: {what} limit {value} is not allowed ({why})")]
    BadLimit {
        joint: String,
        what: &'static str,
        value: f64,
        why: &'static str,
    },
}
