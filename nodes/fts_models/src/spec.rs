//! The serde mirror of a model YAML file (see the crate documentation for the format).
//! Validation of values happens in [`crate::model`]; this module only parses.

use serde::Deserialize;
use std::collections::BTreeMap;

/// Top level of a model file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// Unique model id.
    pub id: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The parts.
    pub parts: Vec<PartSpec>,
    /// Named feature points, body frame \[m\].
    #[serde(default)]
    pub feature_points: BTreeMap<String, [f64; 3]>,
    /// Rotations under which the model looks identical (identity is implied).
    #[serde(default)]
    pub symmetry: Vec<RotationSpec>,
    /// Retro-reflectors (cooperative target).
    #[serde(default)]
    pub retro_reflectors: Vec<RetroSpec>,
}

/// One part: exactly one of the shape fields is set.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    /// Part name, unique in the model.
    pub name: String,
    /// Position of the part frame in the body frame \[m\].
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw of the part frame in the body frame \[rad\] (URDF convention: R = Rz(y) Ry(p) Rx(r)).
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Diffuse (Lambertian) reflectivity at 820 nm, 0..1.
    pub reflectivity: f64,
    /// Box shape.
    #[serde(default, rename = "box")]
    pub box_: Option<BoxSpec>,
    /// Cylinder shape.
    #[serde(default)]
    pub cylinder: Option<CylinderSpec>,
    /// Flat plate shape.
    #[serde(default)]
    pub plate: Option<PlateSpec>,
    /// Sphere shape.
    #[serde(default)]
    pub sphere: Option<SphereSpec>,
    /// Triangle mesh file.
    #[serde(default)]
    pub mesh: Option<MeshSpec>,
}

/// `box: {size: [x, y, z]}`: centred on the part origin.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Full edge lengths \[m\].
    pub size: [f64; 3],
}

/// `cylinder: {radius, length}`: axis along part z, centred on the part origin.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylinderSpec {
    /// Radius \[m\].
    pub radius: f64,
    /// Length along z \[m\].
    pub length: f64,
    /// Whether the end caps are surfaces (default true; false for an open tube or dish rim).
    #[serde(default = "yes")]
    pub caps: bool,
}

fn yes() -> bool {
    true
}

/// `plate: {vertices: [[x, y], ...]}`: planar polygon in the part xy plane, zero thickness, two-sided.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlateSpec {
    /// Polygon vertices in the part xy plane \[m\], counter-clockwise seen from +z.
    pub vertices: Vec<[f64; 2]>,
}

/// `sphere: {radius}` centred on the part origin.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Radius \[m\].
    pub radius: f64,
}

/// `mesh: {file, scale}`: STL or OBJ, path relative to the model file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    /// Mesh file path, relative to the yaml file's directory.
    pub file: String,
    /// Scale factor from file units to metres (default 1).
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

/// A body-frame rotation: either `rpy: [r, p, y]` or `axis: [x, y, z]` + `angle_rad`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotationSpec {
    /// Roll, pitch, yaw \[rad\].
    #[serde(default)]
    pub rpy: Option<[f64; 3]>,
    /// Rotation axis (need not be unit).
    #[serde(default)]
    pub axis: Option<[f64; 3]>,
    /// Rotation angle about `axis` \[rad\].
    #[serde(default)]
    pub angle_rad: Option<f64>,
}

/// A retro-reflector (corner cube) of a cooperative target.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetroSpec {
    /// Name.
    pub name: String,
    /// Centre in the body frame \[m\].
    pub xyz: [f64; 3],
    /// Aperture radius \[m\] (default 0.025).
    #[serde(default = "retro_radius")]
    pub radius_m: f64,
    /// Return relative to a white Lambertian surface at normal incidence (default 1000).
    #[serde(default = "retro_gain")]
    pub gain: f64,
}

fn retro_radius() -> f64 {
    0.025
}
fn retro_gain() -> f64 {
    1000.0
}
