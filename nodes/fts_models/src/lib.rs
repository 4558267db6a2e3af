//! Object models of fts_sensing: the files `config/models/*.yaml` that the scanner simulator renders and
//! the model matcher matches against (VISTA's "library of known objects", section 4 of the ERIM 1988
//! paper), with the faces, edges, vertices and feature points derived from them.
//!
//! # File format
//!
//! ```yaml
//! id: box_satellite                # unique in the library
//! description: free text
//! parts:                           # one primitive each; pose of the part frame in the body frame
//!   - name: bus
//!     xyz: [0, 0, 0]               # m (default 0)
//!     rpy: [0, 0, 0]               # rad, URDF convention R = Rz(yaw) Ry(pitch) Rx(roll) (default 0)
//!     reflectivity: 0.55           # diffuse (Lambertian) at 820 nm, 0..1
//!     box: {size: [1.5, 1.5, 1.5]} # full edge lengths, centred on the part origin
//!   - name: boom
//!     reflectivity: 0.4
//!     cylinder: {radius: 0.05, length: 1.0, caps: true}  # axis along part z, centred; caps default true
//!   - name: array
//!     reflectivity: 0.1
//!     plate: {vertices: [[0, 0], [2, 0], [2, 1], [0, 1]]}  # planar polygon in part xy, thin, two-sided
//!   - name: tank
//!     reflectivity: 0.6
//!     sphere: {radius: 0.2}
//!   - name: hull
//!     reflectivity: 0.5
//!     mesh: {file: meshes/hull.stl, scale: 0.001}  # STL or OBJ, relative to this yaml file
//! feature_points:                  # name -> body-frame point \[m\]
//!   docking_port: [0.75, 0, 0]
//! symmetry:                        # optional: rotations under which the model looks identical
//!   - {axis: [0, 0, 1], angle_rad: 3.141592653589793}
//!   - {rpy: [3.141592653589793, 0, 0]}
//! retro_reflectors:                # optional, cooperative targets only
//!   - {name: rr1, xyz: [0.76, 0.3, 0.3], radius_m: 0.025, gain: 1000}
//! ```
//!
//! Unknown fields are rejected; NaN, infinite, zero or negative sizes, reflectivities outside 0..1,
//! degenerate or self-intersecting plates and unreadable meshes are errors naming file, field and value.
//!
//! # Derived faces
//! Every part yields faces ([`Face`]), numbered `face_id = 1, 2, …` in part order — this is the value of
//! the simulator's `/fts/sim/labels` image (0 = no return). Box: six planes `<part>.±x/±y/±z`;
//! cylinder: `<part>.side` (+ caps `<part>.±z`); plate: `<part>.face` (two-sided); sphere:
//! `<part>.surface`; mesh: coplanar edge-adjacent triangles grouped into planar faces `<part>.f<k>`.
//! [`Relations`] adds edges (dihedral angle, convexity), vertices (≥ 3 faces) and adjacency.
//!
//! # Example
//! ```
//! let text = "id: cube\nparts:\n  - {name: c, reflectivity: 0.5, box: {size: [1, 1, 1]}}\n";
//! let m = fts_models::ObjectModel::from_yaml_str(text, "cube.yaml".as_ref(), ".".as_ref()).unwrap();
//! assert_eq!(m.faces.len(), 6);
//! assert_eq!(m.relations.edges.len(), 12);
//! assert_eq!(m.relations.vertices.len(), 8);
//! ```
#![warn(missing_docs)]

mod error;
mod geometry;
mod mesh;
mod model;
mod relations;
mod spec;

pub use error::ModelError;
pub use geometry::circle_segments;
pub use mesh::COPLANAR_ANGLE_RAD;
pub use model::{
    CAP_POLYGON_VERTICES, Face, FaceKind, ObjectModel, Part, RetroReflector, Shape, TriangleMesh,
    rotation_from_rpy,
};
pub use relations::{Convexity, Edge, EdgeGeometry, RELATION_TOLERANCE_M, Relations, Vertex};

use std::path::{Path, PathBuf};

/// A set of models with unique ids, loaded from a directory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelLibrary {
    /// Models sorted by file name.
    pub models: Vec<ObjectModel>,
}

impl ModelLibrary {
    /// Load every `*.yaml` / `*.yml` file of a directory (not recursive), in file-name order.
    ///
    /// # Errors
    /// The first file that fails to load, a duplicate id, or an empty directory.
    pub fn load_dir(path: impl AsRef<Path>) -> Result<ModelLibrary, ModelError> {
        let path = path.as_ref();
        let io = |source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut files: Vec<PathBuf> = Vec::new();
        for entry in std::fs::read_dir(path).map_err(io)? {
            let p = entry.map_err(io)?.path();
            let is_yaml = p
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e == "yaml" || e == "yml");
            if is_yaml && p.is_file() {
                files.push(p);
            }
        }
        files.sort();
        if files.is_empty() {
            return Err(ModelError::EmptyLibrary {
                path: path.to_path_buf(),
            });
        }
        let mut models: Vec<ObjectModel> = Vec::with_capacity(files.len());
        for f in files {
            let m = ObjectModel::from_yaml_file(&f)?;
            if let Some(first) = models.iter().find(|o| o.id == m.id) {
                return Err(ModelError::DuplicateId {
                    id: m.id,
                    first: first.source.clone(),
                    second: f,
                });
            }
            models.push(m);
        }
        Ok(ModelLibrary { models })
    }

    /// The model with this id.
    pub fn get(&self, id: &str) -> Option<&ObjectModel> {
        self.models.iter().find(|m| m.id == id)
    }

    /// Model ids in library order.
    pub fn ids(&self) -> impl Iterator<Item = &str> {
        self.models.iter().map(|m| m.id.as_str())
    }
}
