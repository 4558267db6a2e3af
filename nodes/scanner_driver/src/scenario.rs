//! Scenario files (`config/scenarios/*.yaml`): which objects are where, how they move, how the
//! platform rolls, pitches and yaws, and where the sun is.
//!
//! ```yaml
//! description: free text
//! models_dir: ../models          # model library, relative to this file
//! duration_s: 490                # scenario time wraps to 0 after this (the scenario repeats)
//! sun_direction_odom: [0.3, -0.8, 0.5]   # towards the sun, odom frame (normalised on load)
//! platform:                      # odom_from_base_link roll/pitch/yaw profile (motion::PlatformProfile)
//!   amplitude_rpy_rad: [0.002, 0.003, 0.002]
//!   frequency_hz: [0.05, 0.04, 0.03]
//! objects:                       # objects[0] is the target (truth, labels = its face ids)
//!   - name: target
//!     model: box_satellite       # model id in models_dir
//!     translation: {glideslope: {start_position_m: [100, 0, 0.45], final_position_m: [2.6, 0, 0.45], time_constant_s: 80}}
//!     attitude: {rpy_rad: [0, 0, 3.14159], angular_velocity_rad_s: [0.0, 0.0, 0.01]}
//!     retro_reflectors: [{name: rr1, xyz: [0.76, 0.3, 0.3]}]   # optional, adds to the model's
//! ```
//!
//! Labels: object k's faces are numbered after those of objects 0..k, so the target's labels are its
//! `face_id`s and every object's labels are distinct.

use crate::error::ScannerError;
use crate::motion::{Attitude, ObjectMotion, PlatformProfile, Translation};
use fts_models::{ObjectModel, RetroReflector};
use nalgebra::{Point3, Unit, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioSpec {
    #[serde(default)]
    description: String,
    #[serde(default = "default_models_dir")]
    models_dir: String,
    duration_s: f64,
    #[serde(default = "default_sun")]
    sun_direction_odom: [f64; 3],
    #[serde(default)]
    platform: PlatformProfile,
    objects: Vec<ObjectSpec>,
}

fn default_models_dir() -> String {
    "../models".into()
}
fn default_sun() -> [f64; 3] {
    [0.3, -0.8, 0.5]
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectSpec {
    name: String,
    model: String,
    translation: TranslationSpec,
    #[serde(default)]
    attitude: Attitude,
    #[serde(default)]
    retro_reflectors: Vec<RetroSpec>,
}

/// `translation:` holds exactly one of `linear`, `glideslope`, `clohessy_wiltshire`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TranslationSpec {
    #[serde(default)]
    linear: Option<LinearSpec>,
    #[serde(default)]
    glideslope: Option<GlideslopeSpec>,
    #[serde(default)]
    clohessy_wiltshire: Option<CwSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinearSpec {
    position_m: [f64; 3],
    #[serde(default)]
    velocity_m_s: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct GlideslopeSpec {
    start_position_m: [f64; 3],
    final_position_m: [f64; 3],
    time_constant_s: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CwSpec {
    position_m: [f64; 3],
    velocity_m_s: [f64; 3],
    mean_motion_rad_s: f64,
}

impl TranslationSpec {
    fn resolve(&self, path: &Path, field: &str) -> Result<Translation, ScannerError> {
        match (&self.linear, &self.glideslope, &self.clohessy_wiltshire) {
            (Some(l), None, None) => Ok(Translation::Linear {
                position_m: l.position_m,
                velocity_m_s: l.velocity_m_s,
            }),
            (None, Some(g), None) => Ok(Translation::Glideslope {
                start_position_m: g.start_position_m,
                final_position_m: g.final_position_m,
                time_constant_s: g.time_constant_s,
            }),
            (None, None, Some(c)) => Ok(Translation::ClohessyWiltshire {
                position_m: c.position_m,
                velocity_m_s: c.velocity_m_s,
                mean_motion_rad_s: c.mean_motion_rad_s,
            }),
            _ => Err(err(
                path,
                format!(
                    "field `{field}`: give exactly one of linear, glideslope, clohessy_wiltshire"
                ),
            )),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RetroSpec {
    name: String,
    xyz: [f64; 3],
    #[serde(default = "retro_radius")]
    radius_m: f64,
    #[serde(default = "retro_gain")]
    gain: f64,
}
fn retro_radius() -> f64 {
    0.025
}
fn retro_gain() -> f64 {
    1000.0
}

/// One object of a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneObject {
    /// Name in the scenario.
    pub name: String,
    /// The model (with any scenario retro-reflectors appended).
    pub model: ObjectModel,
    /// Motion.
    pub motion: ObjectMotion,
    /// Added to the model's face ids in the label image.
    pub label_offset: u16,
}

/// A loaded scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The file it came from.
    pub source: PathBuf,
    /// Free text.
    pub description: String,
    /// Scenario time wraps to 0 after this \[s\].
    pub duration_s: f64,
    /// Unit vector towards the sun in `odom`.
    pub sun_direction_odom: Unit<Vector3<f64>>,
    /// Platform attitude profile.
    pub platform: PlatformProfile,
    /// Objects; `objects[0]` is the target.
    pub objects: Vec<SceneObject>,
}

fn err(path: &Path, message: String) -> ScannerError {
    ScannerError::Scenario {
        path: path.to_path_buf(),
        message,
    }
}

fn finite(path: &Path, field: &str, v: &[f64]) -> Result<(), ScannerError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(err(
            path,
            format!("field `{field}` = {v:?}: every value must be finite"),
        ))
    }
}

impl Scenario {
    /// Load a scenario file and the models it names.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScannerError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScannerError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let spec: ScenarioSpec =
            serde_yaml_ng::from_str(&text).map_err(|e| err(path, e.to_string()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let models_dir = dir.join(&spec.models_dir);
        if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
            return Err(err(
                path,
                format!(
                    "field `duration_s` = {}: must be a finite number > 0",
                    spec.duration_s
                ),
            ));
        }
        finite(path, "sun_direction_odom", &spec.sun_direction_odom)?;
        let Some(sun) = Unit::try_new(Vector3::from(spec.sun_direction_odom), 1e-9) else {
            return Err(err(
                path,
                format!(
                    "field `sun_direction_odom` = {:?}: must be non-zero",
                    spec.sun_direction_odom
                ),
            ));
        };
        let p = &spec.platform;
        for (f, v) in [
            ("platform.offset_rpy_rad", p.offset_rpy_rad),
            ("platform.rate_rpy_rad_s", p.rate_rpy_rad_s),
            ("platform.amplitude_rpy_rad", p.amplitude_rpy_rad),
            ("platform.frequency_hz", p.frequency_hz),
            ("platform.phase_rad", p.phase_rad),
        ] {
            finite(path, f, &v)?;
        }
        if spec.objects.is_empty() {
            return Err(err(
                path,
                "field `objects` = []: at least one object (the target) is needed".into(),
            ));
        }
        let mut objects = Vec::new();
        let mut label_offset: usize = 0;
        for (k, o) in spec.objects.iter().enumerate() {
            let f = |s: &str| format!("objects[{k}].{s}");
            let translation = o.translation.resolve(path, &f("translation"))?;
            match &translation {
                Translation::Linear {
                    position_m,
                    velocity_m_s,
                } => finite(
                    path,
                    &f("translation.linear"),
                    &[position_m.as_slice(), velocity_m_s.as_slice()].concat(),
                )?,
                Translation::Glideslope {
                    start_position_m,
                    final_position_m,
                    time_constant_s,
                } => {
                    finite(
                        path,
                        &f("translation.glideslope"),
                        &[start_position_m.as_slice(), final_position_m.as_slice()].concat(),
                    )?;
                    if !(time_constant_s.is_finite() && *time_constant_s > 0.0) {
                        return Err(err(
                            path,
                            format!(
                                "field `{}` = {time_constant_s}: must be > 0",
                                f("translation.glideslope.time_constant_s")
                            ),
                        ));
                    }
                }
                Translation::ClohessyWiltshire {
                    position_m,
                    velocity_m_s,
                    mean_motion_rad_s,
                } => {
                    finite(
                        path,
                        &f("translation.clohessy_wiltshire"),
                        &[position_m.as_slice(), velocity_m_s.as_slice()].concat(),
                    )?;
                    if !(mean_motion_rad_s.is_finite() && *mean_motion_rad_s >= 0.0) {
                        return Err(err(
                            path,
                            format!(
                                "field `{}` = {mean_motion_rad_s}: must be ≥ 0",
                                f("translation.clohessy_wiltshire.mean_motion_rad_s")
                            ),
                        ));
                    }
                }
            }
            finite(
                path,
                &f("attitude"),
                &[o.attitude.rpy_rad, o.attitude.angular_velocity_rad_s].concat(),
            )?;
            let file = models_dir.join(format!("{}.yaml", o.model));
            if !file.is_file() {
                return Err(err(
                    path,
                    format!(
                        "field `{}` = {}: no model file {}",
                        f("model"),
                        o.model,
                        file.display()
                    ),
                ));
            }
            let mut model = ObjectModel::from_yaml_file(&file)?;
            for (r, s) in o.retro_reflectors.iter().enumerate() {
                finite(path, &f(&format!("retro_reflectors[{r}].xyz")), &s.xyz)?;
                if !(s.radius_m > 0.0
                    && s.radius_m.is_finite()
                    && s.gain > 0.0
                    && s.gain.is_finite())
                {
                    return Err(err(
                        path,
                        format!(
                            "field `{}` = radius {} gain {}: both must be > 0",
                            f(&format!("retro_reflectors[{r}]")),
                            s.radius_m,
                            s.gain
                        ),
                    ));
                }
                model.retro_reflectors.push(RetroReflector {
                    name: s.name.clone(),
                    position: Point3::from(s.xyz),
                    radius_m: s.radius_m,
                    gain: s.gain,
                });
            }
            let faces = model.faces.len();
            if label_offset + faces > u16::MAX as usize {
                return Err(err(
                    path,
                    format!(
                        "the objects have more than {} faces in total; labels are 16-bit",
                        u16::MAX
                    ),
                ));
            }
            objects.push(SceneObject {
                name: o.name.clone(),
                model,
                motion: ObjectMotion {
                    translation,
                    attitude: o.attitude.clone(),
                },
                label_offset: label_offset as u16,
            });
            label_offset += faces;
        }
        Ok(Scenario {
            source: path.to_path_buf(),
            description: spec.description,
            duration_s: spec.duration_s,
            sun_direction_odom: sun,
            platform: spec.platform,
            objects,
        })
    }

    /// Scenario time for wall/sim time `t` \[s\]: wraps to 0 after `duration_s`.
    pub fn scenario_time(&self, t: f64) -> f64 {
        t.rem_euclid(self.duration_s)
    }
}
