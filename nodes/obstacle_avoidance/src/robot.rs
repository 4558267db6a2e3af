//! The robot model: a URDF loaded with `urdf_rs::read_from_string`, validated into a kinematic tree with
//! parry collision shapes, and its forward kinematics.
//!
//! Paper, section 5: collision avoidance "between the robots and their workspaces" needs the robot's own
//! geometry in the frame of the range data. The model is loaded once; FK is a pure function of joint
//! positions.
//!
//! # Collision geometry
//! - `<box>`, `<sphere>`: parry `Cuboid`, `Ball`.
//! - `<cylinder>`: URDF cylinders run along z, parry's along y, so the shape is rotated by +90° about x.
//! - Capsules: urdfdom (RViz, robot_state_publisher, MoveIt) has no capsule element, so our URDF writes a
//!   capsule as a `<cylinder>` plus two `<sphere>`s of the same radius centred on the cylinder's end
//!   faces, in the same link. The loader fuses every such triple into one exact parry `Capsule` (fewer
//!   shapes, exact distances). The `<capsule radius length>` extension that urdf-rs parses is accepted too
//!   (`length` is the cylindrical part, as for SDF).
//! - `<mesh>` (STL or OBJ, with `scale`): replaced by the convex hull of its vertices. The hull encloses
//!   the mesh, so distances are conservative (never larger than to the true mesh) and a voxel inside the
//!   mesh is a collision, which a triangle soup would miss. Other formats (e.g. `.dae`) are rejected.
//! - Mesh paths: `package://pkg/...` through [`MeshResolver`]'s package map and search roots (our own
//!   resolver: urdf-rs's panics without a ROS install), `file://` and absolute paths, and paths relative
//!   to the URDF's directory.

use std::collections::{HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use parry3d::bounding_volume::{BoundingSphere, BoundingVolume};
use parry3d::shape::SharedShape;

use crate::error::{Error, Result};

/// Single-precision isometry used by the collision code (parry3d is f32).
pub type Iso32 = Isometry3<f32>;

/// Resolves mesh filenames of a URDF to files: `package://`, `file://`, absolute and relative paths.
#[derive(Debug, Clone, Default)]
pub struct MeshResolver {
    /// Directory relative mesh paths are taken from (normally the URDF's directory).
    pub base_dir: Option<PathBuf>,
    /// Explicit package directories: `package://name/rest` -> `dir/rest`.
    pub packages: HashMap<String, PathBuf>,
    /// Roots searched for `root/name/rest` and `root/share/name/rest` (install spaces,
    /// `AMENT_PREFIX_PATH` entries, source trees).
    pub search_roots: Vec<PathBuf>,
}

impl MeshResolver {
    /// A resolver for a URDF file at `urdf_path`: relative paths from its directory, and its
    /// directory's parent and grandparent as search roots (so `package://pkg/..` finds a sibling
    /// package directory `pkg/`).
    pub fn for_urdf_file(urdf_path: &Path) -> Self {
        let base = urdf_path.parent().map(Path::to_path_buf);
        let mut roots = Vec::new();
        if let Some(b) = &base {
            roots.push(b.clone());
            if let Some(p) = b.parent() {
                roots.push(p.to_path_buf());
                if let Some(pp) = p.parent() {
                    roots.push(pp.to_path_buf());
                }
            }
        }
        Self {
            base_dir: base,
            packages: HashMap::new(),
            search_roots: roots,
        }
    }

    /// Adds an explicit package directory.
    pub fn with_package(mut self, name: impl Into<String>, dir: impl Into<PathBuf>) -> Self {
        self.packages.insert(name.into(), dir.into());
        self
    }

    /// Candidate paths for a filename, in the order they are tried.
    pub fn candidates(&self, filename: &str) -> Vec<PathBuf> {
        if let Some(rest) = filename.strip_prefix("package://") {
            let (pkg, rel) = rest.split_once('/').unwrap_or((rest, ""));
            let mut out = Vec::new();
            if let Some(dir) = self.packages.get(pkg) {
                out.push(dir.join(rel));
            }
            for root in &self.search_roots {
                out.push(root.join(pkg).join(rel));
                out.push(root.join("share").join(pkg).join(rel));
            }
            out
        } else if let Some(abs) = filename.strip_prefix("file://") {
            vec![PathBuf::from(abs)]
        } else if Path::new(filename).is_absolute() {
            vec![PathBuf::from(filename)]
        } else {
            match &self.base_dir {
                Some(b) => vec![b.join(filename)],
                None => vec![PathBuf::from(filename)],
            }
        }
    }

    /// The first existing candidate, or every path tried.
    pub fn resolve(&self, filename: &str) -> std::result::Result<PathBuf, Vec<PathBuf>> {
        let c = self.candidates(filename);
        match c.iter().find(|p| p.is_file()) {
            Some(p) => Ok(p.clone()),
            None => Err(c),
        }
    }
}

/// What a collision shape was made from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShapeKind {
    /// `<box>`.
    Box,
    /// `<sphere>`.
    Sphere,
    /// `<cylinder>`.
    Cylinder,
    /// A fused cylinder + two spheres, or `<capsule>`.
    Capsule,
    /// Convex hull of a `<mesh>`.
    MeshHull,
}

/// One collision shape of a link.
#[derive(Clone)]
pub struct CollisionShape {
    /// The collision element's name, or `collision[i]`.
    pub name: String,
    /// What it was made from.
    pub kind: ShapeKind,
    /// Pose of the shape in its link's frame (for cylinders this includes the z-to-y rotation).
    pub link_from_shape: Iso32,
    /// The parry shape.
    pub shape: SharedShape,
}

impl std::fmt::Debug for CollisionShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionShape")
            .field("name", &self.name)
            .field("kind", &self.kind)
            .field("link_from_shape", &self.link_from_shape)
            .finish()
    }
}

/// A link of the model.
#[derive(Debug, Clone)]
pub struct Link {
    /// URDF name.
    pub name: String,
    /// Collision shapes (empty for pure frames).
    pub shapes: Vec<CollisionShape>,
    /// Bounding sphere of all shapes in the link frame (None without shapes).
    pub bounding_sphere: Option<BoundingSphere>,
}

/// The kind of a joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis.
    Prismatic,
    /// Rigid.
    Fixed,
}

/// A mimic relation, resolved to an independent joint: `q = multiplier * q_source + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mimic {
    /// Index of the independent source joint.
    pub source: usize,
    /// Multiplier.
    pub multiplier: f64,
    /// Offset [rad or m].
    pub offset: f64,
}

/// A joint of the model.
#[derive(Debug, Clone)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Kind.
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// `<origin>`: parent link frame from joint frame at zero position.
    pub parent_from_joint: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Position limits [rad or m] (None for continuous and fixed).
    pub limits: Option<(f64, f64)>,
    /// Velocity limit [rad/s or m/s] (0 if not given).
    pub velocity_limit: f64,
    /// Mimic relation (resolved to an independent joint).
    pub mimic: Option<Mimic>,
}

impl Joint {
    /// True for revolute, continuous and prismatic joints that are not mimics: the joints a
    /// JointState sets.
    pub fn is_independent(&self) -> bool {
        self.kind != JointKind::Fixed && self.mimic.is_none()
    }

    /// Joint frame motion for position `q`.
    pub fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => Isometry3::identity(),
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// Positions of every joint, indexed like [`RobotModel::joints`] (fixed and mimic entries are ignored
/// on input and filled in by [`RobotModel::resolve_mimics`]).
#[derive(Debug, Clone, PartialEq)]
pub struct JointPositions(pub Vec<f64>);

/// A validated robot model.
#[derive(Debug, Clone)]
pub struct RobotModel {
    name: String,
    links: Vec<Link>,
    joints: Vec<Joint>,
    root: usize,
    /// Joint indices, parents before children.
    joint_order: Vec<usize>,
    /// Joint whose child is the link.
    parent_joint: Vec<Option<usize>>,
    link_index: HashMap<String, usize>,
    joint_index: HashMap<String, usize>,
}

impl RobotModel {
    /// Loads a URDF file, resolving meshes with `resolver` (see [`MeshResolver::for_urdf_file`]).
    pub fn load(path: &Path, resolver: &MeshResolver) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::UrdfRead {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::from_urdf_str(&text, resolver)
    }

    /// Parses and validates URDF text.
    ///
    /// # Errors
    /// Unexpanded xacro, an empty robot, duplicate names, unknown links or mimic joints, a link
    /// structure that is not a tree, unsupported joint types, unsupported or invalid geometry, and
    /// missing or unreadable meshes: each naming the element.
    pub fn from_urdf_str(text: &str, resolver: &MeshResolver) -> Result<Self> {
        if let Some(element) = find_xacro(text) {
            return Err(Error::UnexpandedXacro { element });
        }
        crate::urdf_xml::check(text)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| Error::UrdfSyntax {
            message: e.to_string(),
        })?;
        if robot.links.is_empty() {
            return Err(Error::EmptyRobot { robot: robot.name });
        }

        let mut link_index = HashMap::new();
        let mut links = Vec::with_capacity(robot.links.len());
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.clone(), i).is_some() {
                return Err(Error::DuplicateName {
                    element: "link",
                    name: l.name.clone(),
                });
            }
            let shapes = build_link_shapes(l, resolver)?;
            let bounding_sphere = link_bounding_sphere(&shapes);
            links.push(Link {
                name: l.name.clone(),
                shapes,
                bounding_sphere,
            });
        }

        let mut joint_index = HashMap::new();
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut parent_joint: Vec<Option<usize>> = vec![None; links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            if joint_index.insert(j.name.clone(), ji).is_some() {
                return Err(Error::DuplicateName {
                    element: "joint",
                    name: j.name.clone(),
                });
            }
            let find = |name: &str, role: &'static str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| Error::UnknownLink {
                        joint: j.name.clone(),
                        role,
                        link: name.to_owned(),
                    })
            };
            let parent = find(&j.parent.link, "parent")?;
            let child = find(&j.child.link, "child")?;
            if parent == child {
                return Err(Error::NotATree {
                    reason: format!(
                        "joint '{}' has link '{}' as its own parent",
                        j.name, j.parent.link
                    ),
                });
            }
            if let Some(prev) = parent_joint[child] {
                return Err(Error::NotATree {
                    reason: format!(
                        "link '{}' is the child of both joint '{}' and joint '{}'",
                        j.child.link, robot.joints[prev].name, j.name
                    ),
                });
            }
            parent_joint[child] = Some(ji);
            joints.push(build_joint(j, parent, child)?);
        }

        // Mimics: resolve names, then chase chains to an independent joint.
        let mut raw_mimic: Vec<Option<(usize, f64, f64)>> = vec![None; joints.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            if let Some(m) = &j.mimic {
                let src = joint_index
                    .get(&m.joint)
                    .copied()
                    .filter(|&s| joints[s].kind != JointKind::Fixed && s != ji)
                    .ok_or_else(|| Error::UnknownMimicJoint {
                        joint: j.name.clone(),
                        mimicked: m.joint.clone(),
                    })?;
                if joints[ji].kind == JointKind::Fixed {
                    return Err(Error::InvalidJoint {
                        joint: j.name.clone(),
                        reason: "a fixed joint cannot mimic another joint".into(),
                    });
                }
                let mult = m.multiplier.unwrap_or(1.0);
                let off = m.offset.unwrap_or(0.0);
                if !mult.is_finite() || !off.is_finite() {
                    return Err(Error::InvalidJoint {
                        joint: j.name.clone(),
                        reason: "mimic multiplier/offset must be finite".into(),
                    });
                }
                raw_mimic[ji] = Some((src, mult, off));
            }
        }
        for ji in 0..joints.len() {
            let Some((mut src, mut mult, mut off)) = raw_mimic[ji] else {
                continue;
            };
            let mut steps = 0;
            while let Some((s2, m2, o2)) = raw_mimic[src] {
                // q_src = m2 * q_s2 + o2  =>  q = mult * (m2 q_s2 + o2) + off
                off += mult * o2;
                mult *= m2;
                src = s2;
                steps += 1;
                if steps > joints.len() {
                    return Err(Error::MimicCycle {
                        joint: joints[ji].name.clone(),
                    });
                }
            }
            joints[ji].mimic = Some(Mimic {
                source: src,
                multiplier: mult,
                offset: off,
            });
        }

        // Tree: exactly one root, every link reachable.
        let roots: Vec<usize> = (0..links.len())
            .filter(|&i| parent_joint[i].is_none())
            .collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|&i| links[i].name.as_str()).collect();
            return Err(Error::NotATree {
                reason: if roots.is_empty() {
                    "every link has a parent (cycle)".to_owned()
                } else {
                    format!(
                        "{} root links ({}); exactly one expected",
                        roots.len(),
                        names.join(", ")
                    )
                },
            });
        }
        let root = roots[0];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (ji, j) in joints.iter().enumerate() {
            children[j.parent].push(ji);
        }
        let mut joint_order = Vec::with_capacity(joints.len());
        let mut seen = vec![false; links.len()];
        let mut queue = VecDeque::from([root]);
        seen[root] = true;
        while let Some(l) = queue.pop_front() {
            for &ji in &children[l] {
                let c = joints[ji].child;
                if !seen[c] {
                    seen[c] = true;
                    joint_order.push(ji);
                    queue.push_back(c);
                }
            }
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(Error::NotATree {
                reason: format!(
                    "link '{}' is not reachable from root '{}' (cycle)",
                    links[i].name, links[root].name
                ),
            });
        }

        Ok(Self {
            name: robot.name,
            links,
            joints,
            root,
            joint_order,
            parent_joint,
            link_index,
            joint_index,
        })
    }

    /// Robot name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Links, indexed as in the URDF.
    pub fn links(&self) -> &[Link] {
        &self.links
    }
    /// Joints, indexed as in the URDF.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }
    /// Index of the root link.
    pub fn root(&self) -> usize {
        self.root
    }
    /// Joint indices with parents before children.
    pub fn joint_order(&self) -> &[usize] {
        &self.joint_order
    }
    /// The joint whose child is `link` (None for the root).
    pub fn parent_joint(&self, link: usize) -> Option<usize> {
        self.parent_joint[link]
    }
    /// Link index by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.link_index.get(name).copied()
    }
    /// Joint index by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_index.get(name).copied()
    }
    /// Parent link of `link` (None for the root).
    pub fn parent_link(&self, link: usize) -> Option<usize> {
        self.parent_joint[link].map(|j| self.joints[j].parent)
    }

    /// Default positions: zero, clamped into each joint's limits.
    pub fn default_positions(&self) -> JointPositions {
        let mut q: Vec<f64> = self
            .joints
            .iter()
            .map(|j| match j.limits {
                Some((lo, hi)) => 0.0_f64.clamp(lo, hi),
                None => 0.0,
            })
            .collect();
        self.resolve_mimics_vec(&mut q);
        JointPositions(q)
    }

    /// Overwrites mimic joints' entries from their sources.
    pub fn resolve_mimics(&self, q: &mut JointPositions) {
        self.resolve_mimics_vec(&mut q.0);
    }

    fn resolve_mimics_vec(&self, q: &mut [f64]) {
        for (ji, j) in self.joints.iter().enumerate() {
            if let Some(m) = j.mimic {
                q[ji] = m.multiplier * q[m.source] + m.offset;
            }
        }
    }

    /// Forward kinematics: `root_from_link` for every link, from joint positions (mimic entries are
    /// computed from their sources; fixed entries ignored).
    ///
    /// # Panics
    /// Never: positions shorter than the joint list are treated as zero.
    pub fn forward_kinematics(&self, q: &JointPositions) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        let value = |ji: usize| -> f64 {
            let j = &self.joints[ji];
            match j.mimic {
                Some(m) => m.multiplier * q.0.get(m.source).copied().unwrap_or(0.0) + m.offset,
                None => q.0.get(ji).copied().unwrap_or(0.0),
            }
        };
        for &ji in &self.joint_order {
            let j = &self.joints[ji];
            poses[j.child] = poses[j.parent] * j.parent_from_joint * j.motion(value(ji));
        }
        poses
    }

    /// `frame_from_link` for every link: FK re-expressed in link `frame` (e.g. `base_link` when the
    /// URDF root is `world`).
    pub fn poses_in_frame(&self, q: &JointPositions, frame: usize) -> Vec<Isometry3<f64>> {
        let poses = self.forward_kinematics(q);
        let frame_from_root = poses[frame].inverse();
        poses.into_iter().map(|p| frame_from_root * p).collect()
    }

    /// Links strictly below joint `ji` in the tree (its child and all descendants).
    pub fn subtree_links(&self, ji: usize) -> Vec<usize> {
        let mut out = vec![self.joints[ji].child];
        let mut k = 0;
        while k < out.len() {
            let l = out[k];
            for j in &self.joints {
                if j.parent == l {
                    out.push(j.child);
                }
            }
            k += 1;
        }
        out
    }
}

fn find_xacro(text: &str) -> Option<String> {
    if let Some(pos) = text.find("<xacro:") {
        let tag: String = text[pos + 1..]
            .chars()
            .take_while(|c| !c.is_whitespace() && *c != '>' && *c != '/')
            .collect();
        return Some(format!("<{tag}>"));
    }
    if let Some(pos) = text.find("${") {
        let expr: String = text[pos..].chars().take_while(|c| *c != '}').collect();
        return Some(format!("substitution {expr}}}"));
    }
    None
}

fn pose_to_iso(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

fn finite_pose(p: &urdf_rs::Pose) -> bool {
    p.xyz.0.iter().chain(p.rpy.0.iter()).all(|v| v.is_finite())
}

fn build_joint(j: &urdf_rs::Joint, parent: usize, child: usize) -> Result<Joint> {
    let bad = |reason: String| Error::InvalidJoint {
        joint: j.name.clone(),
        reason,
    };
    let kind = match j.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(Error::UnsupportedJoint {
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            });
        }
    };
    if let Some(reason) = origin_problem(&j.origin) {
        return Err(bad(reason));
    }
    let a = Vector3::from(j.axis.xyz.0);
    let axis = if kind == JointKind::Fixed {
        Unit::new_normalize(Vector3::x())
    } else {
        Unit::try_new(a, 1e-9)
            .filter(|_| a.iter().all(|v| v.is_finite()))
            .ok_or_else(|| bad(format!("axis {:?} is zero or not finite", j.axis.xyz.0)))?
    };
    let limits = match kind {
        JointKind::Revolute | JointKind::Prismatic => {
            let (lo, hi) = (j.limit.lower, j.limit.upper);
            if !lo.is_finite() || !hi.is_finite() || lo > hi {
                return Err(bad(format!(
                    "limit lower {lo} upper {hi}: need finite lower <= upper"
                )));
            }
            Some((lo, hi))
        }
        _ => None,
    };
    Ok(Joint {
        name: j.name.clone(),
        kind,
        parent,
        child,
        parent_from_joint: pose_to_iso(&j.origin),
        axis,
        limits,
        velocity_limit: if j.limit.velocity.is_finite() {
            j.limit.velocity
        } else {
            0.0
        },
        mimic: None,
    })
}

/// Smallest collision size (box side, radius, length) accepted [m]; sizes must be above it.
pub const MIN_SIZE_M: f64 = 1e-6;
/// Largest collision size accepted [m]. Shapes are stored in f32: this keeps every size finite
/// and non-zero in f32 with room for the arithmetic on it.
pub const MAX_SIZE_M: f64 = 1e4;
/// Largest |x|, |y|, |z| of a collision origin, of a joint origin and of a scaled mesh vertex [m].
pub const MAX_OFFSET_M: f64 = 1e4;

/// A size in (MIN_SIZE_M, MAX_SIZE_M] (false for NaN).
fn size_ok(v: f64) -> bool {
    v > MIN_SIZE_M && v <= MAX_SIZE_M
}

fn size_range() -> String {
    format!("in ({MIN_SIZE_M:e}, {MAX_SIZE_M:e}] m")
}

/// An offset within +-MAX_OFFSET_M (false for NaN).
fn offset_ok(v: f64) -> bool {
    v.abs() <= MAX_OFFSET_M
}

/// Why an origin is refused: a non-finite value, or a translation beyond [`MAX_OFFSET_M`].
fn origin_problem(p: &urdf_rs::Pose) -> Option<String> {
    if !finite_pose(p) {
        return Some("origin has a non-finite value".into());
    }
    if !p.xyz.0.iter().all(|&v| offset_ok(v)) {
        return Some(format!(
            "origin xyz {:?} m: each component must be within +-{MAX_OFFSET_M:e} m",
            p.xyz.0
        ));
    }
    None
}

/// Rotation taking parry's cylinder axis (y) to the URDF cylinder axis (z).
fn y_to_z() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

fn to32(iso: &Isometry3<f64>) -> Iso32 {
    iso.cast::<f32>()
}

fn build_link_shapes(l: &urdf_rs::Link, resolver: &MeshResolver) -> Result<Vec<CollisionShape>> {
    struct Raw {
        name: String,
        origin: Isometry3<f64>,
        geom: urdf_rs::Geometry,
    }
    let raws: Vec<Raw> = l
        .collision
        .iter()
        .enumerate()
        .map(|(i, c)| Raw {
            name: c.name.clone().unwrap_or_else(|| format!("collision[{i}]")),
            origin: pose_to_iso(&c.origin),
            geom: c.geometry.clone(),
        })
        .collect();
    for (c, r) in l.collision.iter().zip(&raws) {
        if let Some(reason) = origin_problem(&c.origin) {
            return Err(Error::InvalidGeometry {
                link: l.name.clone(),
                element: r.name.clone(),
                reason,
            });
        }
    }
    let invalid = |r: &Raw, reason: String| Error::InvalidGeometry {
        link: l.name.clone(),
        element: r.name.clone(),
        reason,
    };

    // Capsule fusion: cylinder + two equal spheres on its end-face centres.
    let mut used = vec![false; raws.len()];
    let mut shapes = Vec::new();
    for (i, r) in raws.iter().enumerate() {
        let urdf_rs::Geometry::Cylinder { radius, length } = r.geom else {
            continue;
        };
        if !size_ok(radius) || !size_ok(length) {
            return Err(invalid(
                r,
                format!(
                    "cylinder radius {radius:?} length {length:?} m: each must be {}",
                    size_range()
                ),
            ));
        }
        let axis = r.origin.rotation * Vector3::z();
        let ends = [
            r.origin.translation.vector + axis * (length / 2.0),
            r.origin.translation.vector - axis * (length / 2.0),
        ];
        let tol = 1e-6 * (1.0 + length);
        let mut caps = [None, None];
        for (k, s) in raws.iter().enumerate() {
            if used[k] || k == i {
                continue;
            }
            if let urdf_rs::Geometry::Sphere { radius: rs } = s.geom
                && (rs - radius).abs() <= 1e-9 * (1.0 + radius)
            {
                for e in 0..2 {
                    if caps[e].is_none() && (s.origin.translation.vector - ends[e]).norm() <= tol {
                        caps[e] = Some(k);
                        break;
                    }
                }
            }
        }
        if let [Some(a), Some(b)] = caps {
            used[i] = true;
            used[a] = true;
            used[b] = true;
            let iso = Isometry3::from_parts(r.origin.translation, r.origin.rotation * y_to_z());
            shapes.push(CollisionShape {
                name: r.name.trim_end_matches("_cyl").to_owned(),
                kind: ShapeKind::Capsule,
                link_from_shape: to32(&iso),
                shape: SharedShape::capsule_y((length / 2.0) as f32, radius as f32),
            });
        }
    }

    for (i, r) in raws.iter().enumerate() {
        if used[i] {
            continue;
        }
        let origin32 = to32(&r.origin);
        let (kind, iso, shape) = match &r.geom {
            urdf_rs::Geometry::Box { size } => {
                if !size.0.iter().all(|&v| size_ok(v)) {
                    return Err(invalid(
                        r,
                        format!(
                            "box size {:?} m: each side must be {}",
                            size.0,
                            size_range()
                        ),
                    ));
                }
                (
                    ShapeKind::Box,
                    origin32,
                    SharedShape::cuboid(
                        (size.0[0] / 2.0) as f32,
                        (size.0[1] / 2.0) as f32,
                        (size.0[2] / 2.0) as f32,
                    ),
                )
            }
            urdf_rs::Geometry::Sphere { radius } => {
                if !size_ok(*radius) {
                    return Err(invalid(
                        r,
                        format!("sphere radius {radius:?} m must be {}", size_range()),
                    ));
                }
                (
                    ShapeKind::Sphere,
                    origin32,
                    SharedShape::ball(*radius as f32),
                )
            }
            urdf_rs::Geometry::Cylinder { radius, length } => {
                let iso = Isometry3::from_parts(r.origin.translation, r.origin.rotation * y_to_z());
                (
                    ShapeKind::Cylinder,
                    to32(&iso),
                    SharedShape::cylinder((length / 2.0) as f32, *radius as f32),
                )
            }
            urdf_rs::Geometry::Capsule { radius, length } => {
                if !size_ok(*radius) || !(*length == 0.0 || size_ok(*length)) {
                    return Err(invalid(
                        r,
                        format!(
                            "capsule radius {radius:?} length {length:?} m: the radius must be {0}, \
                             the length 0 or {0}",
                            size_range()
                        ),
                    ));
                }
                let iso = Isometry3::from_parts(r.origin.translation, r.origin.rotation * y_to_z());
                (
                    ShapeKind::Capsule,
                    to32(&iso),
                    SharedShape::capsule_y((length / 2.0) as f32, *radius as f32),
                )
            }
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let scale = scale.map(|s| s.0).unwrap_or([1.0; 3]);
                if !scale.iter().all(|v| v.is_finite() && *v != 0.0) {
                    return Err(invalid(
                        r,
                        format!("mesh scale {scale:?} must be finite and non-zero"),
                    ));
                }
                let pts = load_mesh_points(&l.name, &r.name, filename, resolver)?;
                // Scaled in f64 and bounded before the conversion to f32 (never infinite).
                let pts: Vec<Point3<f32>> = pts
                    .into_iter()
                    .map(|p| {
                        let q = [
                            f64::from(p.x) * scale[0],
                            f64::from(p.y) * scale[1],
                            f64::from(p.z) * scale[2],
                        ];
                        if q.iter().all(|&v| offset_ok(v)) {
                            Ok(Point3::new(q[0] as f32, q[1] as f32, q[2] as f32))
                        } else {
                            Err(invalid(
                                r,
                                format!(
                                    "mesh '{filename}' vertex {q:?} m (scale {scale:?}): each \
                                     coordinate must be within +-{MAX_OFFSET_M:e} m"
                                ),
                            ))
                        }
                    })
                    .collect::<Result<_>>()?;
                let hull = SharedShape::convex_hull(&pts).ok_or_else(|| {
                    invalid(r, format!("mesh '{filename}' is degenerate (flat or < 4 distinct vertices): no convex hull"))
                })?;
                (ShapeKind::MeshHull, origin32, hull)
            }
        };
        shapes.push(CollisionShape {
            name: r.name.clone(),
            kind,
            link_from_shape: iso,
            shape,
        });
    }
    Ok(shapes)
}

fn load_mesh_points(
    link: &str,
    element: &str,
    filename: &str,
    resolver: &MeshResolver,
) -> Result<Vec<Point3<f32>>> {
    let lower = filename.to_ascii_lowercase();
    let is_stl = lower.ends_with(".stl");
    let is_obj = lower.ends_with(".obj");
    if !is_stl && !is_obj {
        return Err(Error::UnsupportedGeometry {
            link: link.to_owned(),
            element: element.to_owned(),
            reason: format!("mesh '{filename}': only STL and OBJ collision meshes are supported"),
        });
    }
    let path = resolver
        .resolve(filename)
        .map_err(|tried| Error::MissingMesh {
            link: link.to_owned(),
            filename: filename.to_owned(),
            tried,
        })?;
    let read_err = |message: String| Error::MeshRead {
        link: link.to_owned(),
        path: path.clone(),
        message,
    };
    let bytes = std::fs::read(&path).map_err(|e| read_err(e.to_string()))?;
    let pts: Vec<Point3<f32>> = if is_stl {
        let mut cur = std::io::Cursor::new(bytes);
        let mesh = stl_io::read_stl(&mut cur).map_err(|e| read_err(e.to_string()))?;
        mesh.vertices
            .iter()
            .map(|v| Point3::new(v.0[0], v.0[1], v.0[2]))
            .collect()
    } else {
        let mut reader = std::io::BufReader::new(std::io::Cursor::new(bytes));
        let opts = tobj::LoadOptions {
            triangulate: true,
            ..Default::default()
        };
        let (models, _) =
            tobj::load_obj_buf(&mut reader, &opts, |_| Ok((Vec::new(), Default::default())))
                .map_err(|e| read_err(e.to_string()))?;
        models
            .iter()
            .flat_map(|m| m.mesh.positions.chunks_exact(3))
            .map(|c| Point3::new(c[0], c[1], c[2]))
            .collect()
    };
    if pts.is_empty() {
        return Err(read_err("mesh has no vertices".into()));
    }
    if let Some(p) = pts.iter().find(|p| !p.coords.iter().all(|v| v.is_finite())) {
        return Err(read_err(format!("non-finite vertex {p:?}")));
    }
    Ok(pts)
}

fn link_bounding_sphere(shapes: &[CollisionShape]) -> Option<BoundingSphere> {
    let mut it = shapes
        .iter()
        .map(|s| s.shape.compute_bounding_sphere(&s.link_from_shape));
    let first = it.next()?;
    Some(it.fold(first, |a, b| a.merged(&b)))
}

/// Unused-name helper for diagnostics: names in `names` that are not independent joints of the model.
pub fn unknown_joint_names<'a>(model: &RobotModel, names: &'a [String]) -> Vec<&'a str> {
    let mut seen = HashSet::new();
    names
        .iter()
        .filter(|n| model.joint_index(n).is_none() && seen.insert(n.as_str()))
        .map(String::as_str)
        .collect()
}
