//! Parameters: the shipped YAML equals the defaults, unknown keys and out-of-range values are
//! rejected with the parameter named, and the node state loads the default URDF from the repo root.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use obstacle_avoidance::{Error, ObstacleAvoidance, Params};

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn shipped_yaml_is_the_defaults() {
    let p = root().join("config/obstacle_avoidance.yaml");
    let text = std::fs::read_to_string(&p).unwrap();
    let mut parsed = Params::from_yaml_str(&text, &p).unwrap();
    parsed.package_paths.retain(|s| !s.is_empty());
    assert_eq!(parsed, Params::default());
    // The occupancy approximations reach the map configuration.
    let c = parsed.occupancy_config();
    assert_eq!(c, obstacle_avoidance::OccupancyConfig::default());
    let off = Params {
        discretize: false,
        bracketed_start_voxels: 0.0,
        ..parsed
    }
    .occupancy_config();
    assert!(!off.discretize);
    assert_eq!(off.bracketed_start_voxels, 0.0);
}

#[test]
fn bad_parameters_are_named() {
    let p = Path::new("x.yaml");
    let e = Params::from_yaml_str(
        "obstacle_avoidance:\n  ros__parameters:\n    voxel_size: 0.1\n",
        p,
    )
    .unwrap_err();
    assert!(e.to_string().contains("voxel_size"), "{e}");
    let e = Params::from_yaml_str(
        "obstacle_avoidance:\n  ros__parameters:\n    voxel_size_m: 2.0\n",
        p,
    )
    .unwrap_err();
    assert!(
        matches!(
            &e,
            Error::InvalidParameter {
                name: "voxel_size_m",
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.to_string(), "voxel_size_m = 2: must be 0.01..=0.5 m");
    type Mutator = Box<dyn Fn(&mut Params)>;
    let cases: Vec<(&str, Mutator)> = vec![
        ("stop_margin_m", Box::new(|p| p.stop_margin_m = f64::NAN)),
        ("warning_margin_m", Box::new(|p| p.warning_margin_m = 0.05)),
        ("hit_probability", Box::new(|p| p.hit_probability = 0.4)),
        (
            "workspace_min_m",
            Box::new(|p| p.workspace_min_m = vec![0.0, 1.0]),
        ),
        ("max_bricks", Box::new(|p| p.max_bricks = 1)),
        (
            "bracketed_start_voxels",
            Box::new(|p| p.bracketed_start_voxels = 1.5),
        ),
        (
            "bracketed_start_voxels",
            Box::new(|p| p.bracketed_start_voxels = -0.1),
        ),
        ("query_radius_m", Box::new(|p| p.query_radius_m = 0.1)),
        (
            "package_paths",
            Box::new(|p| p.package_paths = vec!["nodir".into()]),
        ),
    ];
    for (name, f) in cases {
        let mut p = Params::default();
        f(&mut p);
        match p.validate() {
            Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
}

#[test]
fn default_urdf_resolves_from_repo_root_and_below() {
    let s = ObstacleAvoidance::load(Params::default(), &root(), &[]).unwrap();
    assert_eq!(s.checker().model().name(), "fts_telerobot");
    // From a subdirectory the default relative path is found upwards.
    ObstacleAvoidance::load(
        Params::default(),
        &root().join("nodes/obstacle_avoidance/src"),
        &[],
    )
    .unwrap();
    let p = Params {
        urdf_path: "urdf/missing.urdf".into(),
        ..Params::default()
    };
    let e = ObstacleAvoidance::load(p, &root(), &[]).unwrap_err();
    assert!(e.to_string().contains("urdf/missing.urdf"), "{e}");
    let p = Params {
        scanner_frame: "laser".into(),
        ..Params::default()
    };
    let e = ObstacleAvoidance::load(p, &root(), &[]).unwrap_err();
    assert!(
        matches!(
            e,
            Error::UnknownFrame {
                parameter: "scanner_frame",
                ..
            }
        ),
        "{e}"
    );
}

/// Unknown-as-occupied: with nothing observed, every link is surrounded by unknown space and stop is
/// raised; the robot's own padded volume is excluded, so the nearest unknown cube is beyond the
/// self-filter padding (5 cm) but within padding + one voxel diagonal.
#[test]
fn unknown_as_occupied_is_conservative() {
    let p = Params {
        unknown_as_occupied: true,
        ..Params::default()
    };
    let mut s = ObstacleAvoidance::load(p, &root(), &[]).unwrap();
    let r = s.report();
    assert!(r.stop);
    for l in &r.links {
        assert_eq!(l.obstacle, "unknown", "{}", l.link_name);
        assert!(
            l.distance_m < 0.05 + 0.0866 + 1e-6,
            "{} {}",
            l.link_name,
            l.distance_m
        );
    }
    assert!(s.index().unknown_count() > 100_000);
    assert_eq!(s.index().occupied_count(), 0);
}
