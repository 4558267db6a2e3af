//! Parameters: the shipped YAML is exactly the defaults, unknown keys and out-of-range values
//! are rejected with the parameter named.
#![allow(clippy::unwrap_used, missing_docs)]

use segmentation::{SegmentationError, SegmentationParams};

fn shipped() -> SegmentationParams {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/segmentation.yaml"
    ))
    .unwrap();
    let doc: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).unwrap();
    serde_yaml_ng::from_value(doc["segmentation"]["ros__parameters"].clone()).unwrap()
}

#[test]
fn shipped_config_is_the_defaults_and_valid() {
    let p = shipped();
    assert_eq!(p, SegmentationParams::default());
    p.validate().unwrap();
}

#[test]
fn every_parameter_is_in_the_shipped_config() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/segmentation.yaml"
    ))
    .unwrap();
    let v = serde_yaml_ng::to_value(SegmentationParams::default()).unwrap();
    for (k, _) in v.as_mapping().unwrap() {
        let key = k.as_str().unwrap();
        assert!(
            text.contains(&format!("    {key}: ")),
            "{key} missing from config/segmentation.yaml"
        );
    }
}

#[test]
fn unknown_key_is_rejected() {
    let e = serde_yaml_ng::from_str::<SegmentationParams>("window_radius: 2\n").unwrap_err();
    assert!(e.to_string().contains("window_radius"), "{e}");
}

#[test]
fn out_of_range_values_name_the_parameter() {
    type Setter = Box<dyn Fn(&mut SegmentationParams)>;
    let cases: Vec<(&str, Setter)> = vec![
        ("window_radius_px", Box::new(|p| p.window_radius_px = 0)),
        ("min_window_points", Box::new(|p| p.min_window_points = 26)),
        (
            "flat_residual_factor",
            Box::new(|p| p.flat_residual_factor = f64::NAN),
        ),
        (
            "max_incidence_angle_rad",
            Box::new(|p| p.max_incidence_angle_rad = 1.6),
        ),
        ("step_min_jump_m", Box::new(|p| p.step_min_jump_m = -1.0)),
        ("min_surface_pixels", Box::new(|p| p.min_surface_pixels = 1)),
        ("max_pending_frames", Box::new(|p| p.max_pending_frames = 0)),
    ];
    for (name, set) in cases {
        let mut p = SegmentationParams::default();
        set(&mut p);
        match p.validate() {
            Err(SegmentationError::Parameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
        let msg = p.validate().unwrap_err().to_string();
        assert!(msg.contains(name), "{msg}");
    }
}
