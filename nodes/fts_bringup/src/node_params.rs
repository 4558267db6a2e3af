//! The nodes' parameters for the in-process harness, read from the same ROS 2 params files the
//! launch scripts pass to the node binaries (`node_name: ros__parameters:` or `/**:` sections), so
//! that `fts_eval` runs each stage with exactly the parameters the node would run with.
//!
//! Per node, in order: the struct defaults, `config/<node>.yaml`, then every extra file given
//! (e.g. a scenario's `<scenario>.params.yaml`). Names the node does not declare are an error in a
//! section addressed to the node, and ignored in wildcard sections (they may be meant for other
//! nodes), as `fts_node` does for the binaries.

use std::path::{Path, PathBuf};

use fts_node::NodeParams;
use fts_node::params::{coerce, flatten, read_params_file, type_name, unflatten};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// A problem with a params file, naming it and the parameter.
#[derive(Debug, thiserror::Error)]
pub enum NodeParamsError {
    /// The file could not be read or parsed, or a value is invalid.
    #[error("{node}: {source}")]
    Param {
        /// Node name.
        node: String,
        /// The underlying error.
        source: fts_node::params::ParamError,
    },
    /// A parameter the node does not declare.
    #[error("{node}: {file}: unknown parameter '{name}'")]
    Unknown {
        /// Node name.
        node: String,
        /// File.
        file: String,
        /// Parameter.
        name: String,
    },
    /// A value of the wrong type.
    #[error("{node}: {file}: parameter '{name}' must be {expected}, not {given}")]
    Type {
        /// Node name.
        node: String,
        /// File.
        file: String,
        /// Parameter.
        name: String,
        /// Declared type.
        expected: &'static str,
        /// Given type.
        given: &'static str,
    },
}

/// A library parameter struct with its validation, as a [`NodeParams`] for the loader.
pub trait Checked:
    Serialize + DeserializeOwned + schemars::JsonSchema + Default + Clone + Send + Sync + 'static
{
    /// The library's own validation, as text.
    fn check(&self) -> Result<(), String>;
}

macro_rules! checked {
    ($($t:ty),*) => {$(
        impl Checked for $t {
            fn check(&self) -> Result<(), String> {
                self.validate().map_err(|e| e.to_string())
            }
        }
    )*};
}
checked!(
    scanner_driver::ScannerParams,
    segmentation::SegmentationParams,
    model_matching::MatchParams,
    pose_kalman::Params,
    obstacle_avoidance::Params
);

#[derive(Clone, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(transparent)]
struct Wrap<T>(T);

impl<T: Checked> NodeParams for Wrap<T> {
    fn validate(&self) -> Result<(), String> {
        self.0.check()
    }
}

/// The files applied to every node: `config/<node>.yaml` under `root` is added per node by
/// [`load`]; these come after it.
#[derive(Clone, Debug, Default)]
pub struct ParamsFiles {
    /// Repository root (holds `config/`).
    pub root: PathBuf,
    /// Extra files, applied in order after `config/<node>.yaml`.
    pub extra: Vec<PathBuf>,
}

impl ParamsFiles {
    /// Files for `scenario`: its `<stem>.params.yaml` beside it when present, then `extra`.
    pub fn for_scenario(root: &Path, scenario: &Path, extra: &[PathBuf]) -> Self {
        let mut files = Vec::new();
        if let Some(p) = scenario_params_file(scenario) {
            files.push(p);
        }
        files.extend(extra.iter().cloned());
        ParamsFiles {
            root: root.to_path_buf(),
            extra: files,
        }
    }
}

/// `<dir>/<stem>.params.yaml` of a scenario file, if it exists.
pub fn scenario_params_file(scenario: &Path) -> Option<PathBuf> {
    let stem = scenario.file_stem()?.to_str()?;
    let p = scenario.with_file_name(format!("{stem}.params.yaml"));
    p.is_file().then_some(p)
}

/// The parameters of `node` (namespace `/fts`) from the defaults and the files.
pub fn load<T: Checked>(files: &ParamsFiles, node: &str) -> Result<T, NodeParamsError> {
    let err = |source| NodeParamsError::Param {
        node: node.to_string(),
        source,
    };
    let mut map = flatten(&Wrap(T::default())).map_err(err)?;
    let own = files.root.join("config").join(format!("{node}.yaml"));
    let mut list = Vec::new();
    if own.is_file() {
        list.push(own);
    }
    list.extend(files.extra.iter().cloned());
    for file in &list {
        let shown = file.display().to_string();
        for (name, value, wildcard) in read_params_file(file, node, "/fts").map_err(err)? {
            let Some(declared) = map.get(&name) else {
                if wildcard {
                    continue;
                }
                return Err(NodeParamsError::Unknown {
                    node: node.into(),
                    file: shown,
                    name,
                });
            };
            let v = coerce(declared, &value).ok_or_else(|| NodeParamsError::Type {
                node: node.into(),
                file: shown.clone(),
                name: name.clone(),
                expected: type_name(declared),
                given: type_name(&value),
            })?;
            map.insert(name, v);
        }
    }
    unflatten::<Wrap<T>>(&map).map(|w| w.0).map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn config_files_load_for_every_node() {
        let files = ParamsFiles {
            root: root(),
            extra: vec![],
        };
        load::<scanner_driver::ScannerParams>(&files, "scanner_driver").expect("scanner");
        load::<segmentation::SegmentationParams>(&files, "segmentation").expect("segmentation");
        load::<model_matching::MatchParams>(&files, "model_matching").expect("matching");
        load::<pose_kalman::Params>(&files, "pose_kalman").expect("filter");
        load::<obstacle_avoidance::Params>(&files, "obstacle_avoidance").expect("obstacles");
    }

    #[test]
    fn extra_file_overrides_and_unknown_names_are_errors() {
        let dir = std::env::temp_dir().join(format!("fts_bringup_params_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("tmp");
        let f = dir.join("p.yaml");
        std::fs::write(
            &f,
            "scanner_driver:\n  ros__parameters:\n    width: 64\n/**:\n  ros__parameters:\n    not_a_scanner_key: 1\n",
        )
        .expect("write");
        let files = ParamsFiles {
            root: root(),
            extra: vec![f.clone()],
        };
        let p = load::<scanner_driver::ScannerParams>(&files, "scanner_driver").expect("load");
        assert_eq!(p.width, 64);
        std::fs::write(&f, "scanner_driver:\n  ros__parameters:\n    widht: 64\n").expect("write");
        let e = load::<scanner_driver::ScannerParams>(&files, "scanner_driver")
            .expect_err("unknown name");
        assert!(e.to_string().contains("unknown parameter 'widht'"), "{e}");
        std::fs::write(&f, "scanner_driver:\n  ros__parameters:\n    width: wide\n")
            .expect("write");
        let e = load::<scanner_driver::ScannerParams>(&files, "scanner_driver")
            .expect_err("wrong type");
        assert!(e.to_string().contains("'width' must be"), "{e}");
        std::fs::write(&f, "scanner_driver:\n  ros__parameters:\n    width: 0\n").expect("write");
        let e = load::<scanner_driver::ScannerParams>(&files, "scanner_driver")
            .expect_err("out of range");
        assert!(e.to_string().contains("width"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
