//! Parameter validation names the parameter, its value and the allowed range; scenario errors name
//! file, field and value; the shipped config file equals the defaults.
#![allow(clippy::unwrap_used)]

mod common;
use common::*;
use scanner_driver::ScannerParams;
use scanner_driver::scenario::Scenario;

fn check(mut f: impl FnMut(&mut ScannerParams), name: &str, value: &str) {
    let mut p = ScannerParams::default();
    f(&mut p);
    let e = p.validate().unwrap_err().to_string();
    assert!(
        e.contains(name) && e.contains(value),
        "`{e}` should name {name} and {value}"
    );
}

#[test]
fn defaults_are_valid_and_bad_values_are_named() {
    ScannerParams::default().validate().unwrap();
    check(|p| p.width = 0, "width", "0");
    check(|p| p.frame_rate_hz = -1.0, "frame_rate_hz", "-1");
    check(|p| p.fov_azimuth_rad = 4.0, "fov_azimuth_rad", "4");
    check(
        |p| p.fov_elevation_rad = f64::NAN,
        "fov_elevation_rad",
        "NaN",
    );
    check(|p| p.scan_duty = 1.5, "scan_duty", "1.5");
    check(|p| p.max_range_m = 0.1, "max_range_m", "0.1");
    check(
        |p| p.pose_sampling = "sometimes".into(),
        "pose_sampling",
        "sometimes",
    );
    check(
        |p| p.attitude_source = "gps".into(),
        "attitude_source",
        "gps",
    );
    check(|p| p.imu_timeout_s = 0.0, "imu_timeout_s", "0");
    check(|p| p.imu_timeout_s = f64::NAN, "imu_timeout_s", "NaN");
    check(|p| p.imu_clock_jump_s = -1.0, "imu_clock_jump_s", "-1");
    check(
        |p| p.radiometry.laser_power_w = 0.0,
        "radiometry.laser_power_w",
        "0",
    );
    check(
        |p| p.radiometry.optics_efficiency = 2.0,
        "radiometry.optics_efficiency",
        "2",
    );
    check(
        |p| p.modulation.mode = "turbo".into(),
        "modulation.mode",
        "turbo",
    );
    check(
        |p| p.modulation.coarse_frequency_hz[1] = 11e6,
        "modulation.coarse_frequency_hz[1]",
        "11000000",
    );
    check(
        |p| p.modulation.band_max_m.pop().map(|_| ()).unwrap_or(()),
        "modulation.band_max_m",
        "2 entries",
    );
    check(
        |p| p.scanner_mount_xyz_m = vec![0.0],
        "scanner_mount_xyz_m",
        "[0.0]",
    );
    check(|p| p.frames.odom = "/odom".into(), "frames.odom", "'/odom'");
    check(
        |p| p.frames.optical = "scanner optical".into(),
        "frames.optical",
        "no spaces",
    );
    check(
        |p| p.frame_rate_hz = 1e-20,
        "frame_rate_hz",
        "[0.001, 1000]",
    );
}

#[test]
fn shipped_config_file_matches_the_defaults() {
    // config/scanner_driver.yaml is in the ROS params-file shape: {scanner_driver: {ros__parameters: {...}}}.
    let text = std::fs::read_to_string(repo().join("config/scanner_driver.yaml")).unwrap();
    let v: serde_yaml_ng::Value = serde_yaml_ng::from_str(&text).unwrap();
    let params = &v["scanner_driver"]["ros__parameters"];
    let p: ScannerParams = serde_yaml_ng::from_value(params.clone()).unwrap();
    assert_eq!(p, ScannerParams::default());
}

#[test]
fn every_shipped_scenario_loads() {
    for name in [
        "docking_approach",
        "fast_tumble",
        "strut_retrieval",
        "long_range_acquisition",
        "cooperative_targets",
        "hemisphere_sweep",
        "wide_bearing",
        "docking_demo",
    ] {
        let s = Scenario::load(repo().join(format!("config/scenarios/{name}.yaml"))).unwrap();
        assert!(!s.objects.is_empty(), "{name}");
    }
}

#[test]
fn malformed_scenarios_name_field_and_value() {
    let d = std::env::temp_dir().join(format!("scanner_driver_badsc_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let models = repo().join("config/models");
    let cases = [
        (
            "objects:\n  - {name: a, model: box_satellite, translation: {linear: {position_m: [1, 0, 0]}}}\n",
            "duration_s",
        ),
        ("duration_s: -3\nobjects: []\n", "-3"),
        ("duration_s: 10\nobjects: []\n", "objects"),
        (
            "duration_s: 10\nobjects:\n  - {name: a, model: nope, translation: {linear: {position_m: [1, 0, 0]}}}\n",
            "nope",
        ),
        (
            "duration_s: 10\nobjects:\n  - {name: a, model: box_satellite, translation: {}}\n",
            "exactly one",
        ),
        (
            "duration_s: 10\nobjects:\n  - {name: a, model: box_satellite, translation: {linear: {position_m: [.nan, 0, 0]}}}\n",
            "NaN",
        ),
        (
            "duration_s: 10\nobjects:\n  - {name: a, model: box_satellite, translation: {glideslope: {start_position_m: [1, 0, 0], final_position_m: [0, 0, 0], time_constant_s: 0}}}\n",
            "time_constant_s",
        ),
        (
            "duration_s: 10\nsun_direction_odom: [0, 0, 0]\nobjects:\n  - {name: a, model: box_satellite, translation: {linear: {position_m: [1, 0, 0]}}}\n",
            "sun_direction_odom",
        ),
        ("duration_s: 10\nwind: 3\nobjects: []\n", "wind"),
    ];
    for (k, (body, word)) in cases.iter().enumerate() {
        let f = d.join(format!("s{k}.yaml"));
        std::fs::write(&f, format!("models_dir: {}\n{body}", models.display())).unwrap();
        let e = Scenario::load(&f).unwrap_err().to_string();
        assert!(
            e.contains(word) && e.contains(&format!("s{k}.yaml")),
            "case {k}: `{e}` lacks {word}"
        );
    }
}
