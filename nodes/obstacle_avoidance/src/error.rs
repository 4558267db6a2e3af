//! The error type of the obstacle_avoidance library: every variant names the offending element
//! (link, joint, collision element, file, parameter) and says what is wrong with it.

use std::path::PathBuf;

/// Everything that can go wrong while loading a robot, integrating a scan or checking a trajectory.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The URDF text is not well-formed XML or does not follow the URDF schema.
    #[error("URDF is not well-formed: {message}")]
    UrdfSyntax {
        /// The parser's message.
        message: String,
    },
    /// The URDF still contains xacro markup: expand it with `xacro` first.
    #[error("URDF contains unexpanded xacro ({element}): run `xacro` on it first")]
    UnexpandedXacro {
        /// The first xacro construct found, e.g. `<xacro:macro>`.
        element: String,
    },
    /// The URDF parses to a robot without links.
    #[error("URDF robot '{robot}' has no <link> elements (empty robot, or xacro not expanded)")]
    EmptyRobot {
        /// The robot's name attribute.
        robot: String,
    },
    /// Two links or two joints share a name.
    #[error("duplicate {element} name '{name}'")]
    DuplicateName {
        /// `link` or `joint`.
        element: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A joint's parent or child names a link that does not exist.
    #[error("joint '{joint}' references unknown {role} link '{link}'")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link name.
        link: String,
    },
    /// A mimic element names a joint that does not exist (or is fixed).
    #[error("joint '{joint}' mimics unknown or non-moving joint '{mimicked}'")]
    UnknownMimicJoint {
        /// The mimic joint.
        joint: String,
        /// The joint it names.
        mimicked: String,
    },
    /// Mimic joints form a cycle.
    #[error("mimic joints form a cycle through joint '{joint}'")]
    MimicCycle {
        /// A joint on the cycle.
        joint: String,
    },
    /// The links do not form one tree (a link with two parents, several roots, or a cycle).
    #[error("kinematic structure is not a tree: {reason}")]
    NotATree {
        /// What is wrong, naming links and joints.
        reason: String,
    },
    /// A joint type we do not model (floating, planar, spherical).
    #[error(
        "joint '{joint}' has unsupported type '{kind}' (supported: revolute, continuous, prismatic, fixed)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A joint with an invalid axis, limit or origin.
    #[error("joint '{joint}': {reason}")]
    InvalidJoint {
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// Collision geometry we cannot represent (unknown element, unsupported mesh format).
    #[error("link '{link}' collision element '{element}': unsupported geometry: {reason}")]
    UnsupportedGeometry {
        /// The link.
        link: String,
        /// The collision element (its name, or `collision[i]`), or the geometry tag.
        element: String,
        /// Why.
        reason: String,
    },
    /// Collision geometry with invalid dimensions (negative, zero, NaN) or a degenerate mesh.
    #[error("link '{link}' collision element '{element}': invalid geometry: {reason}")]
    InvalidGeometry {
        /// The link.
        link: String,
        /// The collision element.
        element: String,
        /// Why.
        reason: String,
    },
    /// A collision mesh file that cannot be found.
    #[error(
        "link '{link}': mesh '{filename}' not found (tried: {})",
        display_paths(tried)
    )]
    MissingMesh {
        /// The link.
        link: String,
        /// The filename as written in the URDF.
        filename: String,
        /// Every path tried.
        tried: Vec<PathBuf>,
    },
    /// A collision mesh file that cannot be read or parsed.
    #[error("link '{link}': cannot read mesh {path}: {message}")]
    MeshRead {
        /// The link.
        link: String,
        /// The resolved path.
        path: PathBuf,
        /// The reader's message.
        message: String,
    },
    /// The URDF file itself cannot be read.
    #[error("cannot read URDF {path}: {message}")]
    UrdfRead {
        /// The path.
        path: PathBuf,
        /// The I/O message.
        message: String,
    },
    /// A frame named in the parameters is not a link of the robot.
    #[error("frame '{frame}' (parameter {parameter}) is not a link of robot '{robot}'")]
    UnknownFrame {
        /// The frame.
        frame: String,
        /// The parameter naming it.
        parameter: &'static str,
        /// The robot.
        robot: String,
    },
    /// A range scan whose arrays do not fit together.
    #[error("range scan: {0}")]
    InvalidScan(String),
    /// A joint state message whose arrays do not fit together.
    #[error("joint state: {0}")]
    InvalidJointState(String),
    /// A trajectory that cannot be checked.
    #[error("trajectory: {0}")]
    InvalidTrajectory(String),
    /// A parameter outside its allowed range.
    #[error("{name} = {value}: must be {allowed}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Its value, formatted.
        value: String,
        /// The allowed range or rule.
        allowed: String,
    },
    /// A parameter file that cannot be read or parsed.
    #[error("parameters {path}: {message}")]
    ParameterFile {
        /// The file.
        path: PathBuf,
        /// The message.
        message: String,
    },
}

fn display_paths(paths: &[PathBuf]) -> String {
    if paths.is_empty() {
        return "nothing: no base directory or package path configured".to_owned();
    }
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;
