//! URDF loading: our telerobot, a standard industrial arm with package:// meshes, and rejections.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use obstacle_avoidance::robot::{JointKind, ShapeKind};
use obstacle_avoidance::{Error, MeshResolver, RobotModel};

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}
fn telerobot() -> RobotModel {
    let p = repo_root().join("urdf/fts_telerobot.urdf");
    RobotModel::load(&p, &MeshResolver::for_urdf_file(&p)).unwrap()
}

#[test]
fn telerobot_structure() {
    let m = telerobot();
    assert_eq!(m.name(), "fts_telerobot");
    assert_eq!(m.links()[m.root()].name, "base_link");
    for side in ["left", "right"] {
        let arm: Vec<_> = m
            .joints()
            .iter()
            .filter(|j| {
                j.name.starts_with(side) && j.is_independent() && !j.name.contains("finger")
            })
            .collect();
        assert_eq!(arm.len(), 7, "{side} arm has 7 DOF");
        let finger_b = m.joint_index(&format!("{side}_finger_b_joint")).unwrap();
        assert!(m.joints()[finger_b].mimic.is_some());
        assert_eq!(
            m.joints()[m.joint_index(&format!("{side}_wrist_roll_joint")).unwrap()].kind,
            JointKind::Continuous
        );
        assert_eq!(
            m.joints()[m.joint_index(&format!("{side}_finger_a_joint")).unwrap()].kind,
            JointKind::Prismatic
        );
    }
    // Capsules are fused from cylinder + two spheres: one shape per arm link.
    let l = &m.links()[m.link_index("left_upper_arm_roll_link").unwrap()];
    assert_eq!(l.shapes.len(), 1);
    assert_eq!(l.shapes[0].kind, ShapeKind::Capsule);
    let caps = m
        .links()
        .iter()
        .flat_map(|l| &l.shapes)
        .filter(|s| s.kind == ShapeKind::Capsule)
        .count();
    assert_eq!(caps, 14);
}

#[test]
fn ur5_with_package_meshes_loads() {
    let p = fixtures().join("ur5/ur5.urdf");
    let res = MeshResolver::for_urdf_file(&p)
        .with_package("ur_description", fixtures().join("ur_description"));
    let m = RobotModel::load(&p, &res).unwrap();
    assert_eq!(m.links()[m.root()].name, "world");
    assert_eq!(m.joints().iter().filter(|j| j.is_independent()).count(), 6);
    let hulls = m
        .links()
        .iter()
        .flat_map(|l| &l.shapes)
        .filter(|s| s.kind == ShapeKind::MeshHull)
        .count();
    assert_eq!(hulls, 7, "5 STL + 2 OBJ meshes (one relative path)");
    // The search root (the fixture dir's parent chain) also finds the package without an explicit map.
    let res2 = MeshResolver {
        search_roots: vec![fixtures()],
        ..MeshResolver::for_urdf_file(&p)
    };
    RobotModel::load(&p, &res2).unwrap();
}

fn load_str(s: &str) -> Result<RobotModel, Error> {
    RobotModel::from_urdf_str(s, &MeshResolver::default())
}

#[test]
fn rejects_empty_robot() {
    assert!(
        matches!(load_str(r#"<robot name="r"/>"#), Err(Error::EmptyRobot { robot }) if robot == "r")
    );
}

#[test]
fn rejects_unexpanded_xacro() {
    let s = r#"<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
      <xacro:macro name="arm"><link name="a"/></xacro:macro><xacro:arm/></robot>"#;
    match load_str(s) {
        Err(Error::UnexpandedXacro { element }) => assert_eq!(element, "<xacro:macro>"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn rejects_missing_mesh_naming_link_and_paths() {
    let s = r#"<robot name="r"><link name="hand"><collision><geometry>
      <mesh filename="package://nopkg/meshes/hand.stl"/></geometry></collision></link></robot>"#;
    let res = MeshResolver {
        search_roots: vec![PathBuf::from("/nonexistent")],
        ..Default::default()
    };
    match RobotModel::from_urdf_str(s, &res) {
        Err(e @ Error::MissingMesh { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains("hand")
                    && msg.contains("package://nopkg/meshes/hand.stl")
                    && msg.contains("/nonexistent/nopkg/meshes/hand.stl"),
                "{msg}"
            );
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn rejects_unknown_joint_references() {
    let s = r#"<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint></robot>"#;
    assert!(
        matches!(load_str(s), Err(Error::UnknownLink { joint, role: "child", link }) if joint == "j" && link == "ghost")
    );
    let s = r#"<robot name="r"><link name="a"/><link name="b"/>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
      <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="nope"/></joint></robot>"#;
    assert!(
        matches!(load_str(s), Err(Error::UnknownMimicJoint { joint, mimicked }) if joint == "j" && mimicked == "nope")
    );
}

#[test]
fn rejects_unsupported_geometry() {
    let s = r#"<robot name="r"><link name="cone_link"><collision><geometry><cone radius="1" length="1"/></geometry></collision></link></robot>"#;
    match load_str(s) {
        Err(Error::UnsupportedGeometry { link, element, .. }) => {
            assert_eq!(link, "cone_link");
            assert_eq!(element, "<cone>");
        }
        other => panic!("{other:?}"),
    }
    let s = r#"<robot name="r"><link name="l"><collision name="c"><geometry><mesh filename="/tmp/x.dae"/></geometry></collision></link></robot>"#;
    assert!(
        matches!(load_str(s), Err(Error::UnsupportedGeometry { link, element, .. }) if link == "l" && element == "c")
    );
    let s = r#"<robot name="r"><link name="l"><collision><geometry><sphere radius="-1"/></geometry></collision></link></robot>"#;
    assert!(matches!(load_str(s), Err(Error::InvalidGeometry { link, .. }) if link == "l"));
}

#[test]
fn rejects_unsupported_joint_and_non_trees() {
    let s = r#"<robot name="r"><link name="a"/><link name="b"/><joint name="f" type="floating"><parent link="a"/><child link="b"/></joint></robot>"#;
    assert!(matches!(load_str(s), Err(Error::UnsupportedJoint { joint, .. }) if joint == "f"));
    let s = r#"<robot name="r"><link name="a"/><link name="b"/></robot>"#;
    assert!(matches!(load_str(s), Err(Error::NotATree { .. })));
    let s = r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint></robot>"#;
    assert!(
        matches!(load_str(s), Err(Error::NotATree { reason }) if reason.contains("j1") && reason.contains("j2"))
    );
    let s = r#"<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>"#;
    assert!(matches!(load_str(s), Err(Error::InvalidJoint { joint, .. }) if joint == "j"));
}

#[test]
fn rejects_malformed_xml() {
    assert!(matches!(
        load_str("<robot name=\"r\"><link name=\"a\">"),
        Err(Error::UrdfSyntax { .. })
    ));
}

#[test]
fn capsule_extension_and_cylinder_axis() {
    let s = r#"<robot name="r"><link name="a">
      <collision name="cap"><geometry><capsule radius="0.1" length="0.4"/></geometry></collision>
      <collision name="cyl"><origin xyz="1 0 0"/><geometry><cylinder radius="0.1" length="0.4"/></geometry></collision>
      </link></robot>"#;
    let m = load_str(s).unwrap();
    let sh = &m.links()[0].shapes;
    assert_eq!(sh[0].kind, ShapeKind::Capsule);
    // URDF cylinders and capsules run along z: their extent in z is half-length (+ radius for capsules).
    for (s, zext) in [(&sh[0], 0.3f32), (&sh[1], 0.2f32)] {
        let aabb = s.shape.compute_aabb(&s.link_from_shape);
        assert!(
            (aabb.maxs.z - zext).abs() < 1e-5,
            "{:?} {}",
            s.kind,
            aabb.maxs.z
        );
        assert!((aabb.maxs.y - 0.1).abs() < 1e-5);
    }
}

/// A one-link robot whose collision element `c` has `geometry` at `xyz`.
fn one_shape(geometry: &str, xyz: &str) -> String {
    format!(
        r#"<robot name="r"><link name="probe_link"><collision name="c"><origin xyz="{xyz}"/>
        <geometry>{geometry}</geometry></collision></link></robot>"#
    )
}

/// Shapes are stored in f32: a size that fits in f64 but becomes infinite or zero in f32 (or is
/// beyond the stated bound, 1e4 m, or below 1e-6 m) is refused naming the link, the element and
/// the value; every accepted shape has a finite, non-empty f32 bounding box.
#[test]
fn refuses_geometry_that_does_not_fit_in_f32() {
    let geometries = |v: &str| {
        vec![
            format!(r#"<box size="{v} 1 1"/>"#),
            format!(r#"<box size="1 1 {v}"/>"#),
            format!(r#"<sphere radius="{v}"/>"#),
            format!(r#"<cylinder radius="{v}" length="1"/>"#),
            format!(r#"<cylinder radius="0.1" length="{v}"/>"#),
            format!(r#"<capsule radius="{v}" length="1"/>"#),
            format!(r#"<capsule radius="0.1" length="{v}"/>"#),
        ]
    };
    for v in ["1e39", "1e-50", "-1", "0", "20000", "1e-7", "NaN", "inf"] {
        for g in geometries(v) {
            if v == "0" && g.starts_with("<capsule radius=\"0.1\"") {
                continue; // a capsule of length 0 is a sphere
            }
            match load_str(&one_shape(&g, "0 0 0")) {
                Err(e @ Error::InvalidGeometry { .. }) => {
                    let msg = e.to_string();
                    let shown = if v == "1e39" || v == "1e-50" || v == "1e-7" {
                        v.to_owned()
                    } else {
                        format!("{:?}", v.parse::<f64>().unwrap())
                    };
                    assert!(
                        msg.contains("probe_link") && msg.contains("'c'") && msg.contains(&shown),
                        "{g}: {msg} (value shown as {shown})"
                    );
                    assert!(msg.contains("1e4"), "{g}: the bound is stated: {msg}");
                }
                other => panic!("{g} accepted or wrong error: {other:?}"),
            }
        }
    }
    for v in ["1e4", "1.5", "2e-6"] {
        for g in geometries(v) {
            let m = load_str(&one_shape(&g, "0 0 0")).unwrap_or_else(|e| panic!("{g}: {e}"));
            let s = &m.links()[0].shapes[0];
            let aabb = s.shape.compute_aabb(&s.link_from_shape);
            let ext = aabb.maxs - aabb.mins;
            assert!(
                ext.iter().all(|e| e.is_finite() && *e > 0.0),
                "{g}: f32 extents {ext:?}"
            );
        }
    }
    // A zero-length capsule is a sphere.
    load_str(&one_shape(r#"<capsule radius="0.1" length="0"/>"#, "0 0 0")).unwrap();
}

/// Collision and joint origins beyond +-1e4 m (e.g. 1e39 m, infinite in f32) are refused naming
/// the link or joint and the value; 1e4 m is accepted and stays finite in f32.
#[test]
fn refuses_origins_that_do_not_fit_in_f32() {
    for xyz in ["1e39 0 0", "0 -1e39 0", "0 0 20000"] {
        let g = r#"<sphere radius="0.1"/>"#;
        match load_str(&one_shape(g, xyz)) {
            Err(e @ Error::InvalidGeometry { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("probe_link") && msg.contains("origin") && msg.contains("1e4"),
                    "{xyz}: {msg}"
                );
            }
            other => panic!("origin {xyz} accepted or wrong error: {other:?}"),
        }
        let s = format!(
            r#"<robot name="r"><link name="a"/><link name="b"/><joint name="far_joint" type="fixed">
            <origin xyz="{xyz}"/><parent link="a"/><child link="b"/></joint></robot>"#
        );
        match load_str(&s) {
            Err(e @ Error::InvalidJoint { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("far_joint") && msg.contains("origin") && msg.contains("1e4"),
                    "{xyz}: {msg}"
                );
            }
            other => panic!("joint origin {xyz} accepted or wrong error: {other:?}"),
        }
    }
    let m = load_str(&one_shape(r#"<sphere radius="0.1"/>"#, "-1e4 1e4 0")).unwrap();
    let s = &m.links()[0].shapes[0];
    assert!(
        s.link_from_shape
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
    );
    assert_eq!(s.link_from_shape.translation.vector.x, -1e4);
}

/// A mesh scale that puts vertices beyond 1e4 m (infinite in f32 for 1e39) is refused.
#[test]
fn refuses_mesh_scale_beyond_f32() {
    let stl = fixtures().join("ur5/meshes/wrist3.stl");
    for scale in ["1e39 1 1", "1e6 1e6 1e6"] {
        let g = format!(r#"<mesh filename="{}" scale="{scale}"/>"#, stl.display());
        match load_str(&one_shape(&g, "0 0 0")) {
            Err(e @ Error::InvalidGeometry { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("probe_link") && msg.contains("scale") && msg.contains("1e4"),
                    "{scale}: {msg}"
                );
            }
            other => panic!("mesh scale {scale} accepted or wrong error: {other:?}"),
        }
    }
    let g = format!(r#"<mesh filename="{}" scale="2 2 2"/>"#, stl.display());
    load_str(&one_shape(&g, "0 0 0")).unwrap();
}
