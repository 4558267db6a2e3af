//! Forward kinematics against an independent reference: 4x4 homogeneous matrices built here from the
//! raw urdf-rs data (own rpy and Rodrigues formulas), multiplied from the link up to the root; and
//! known closed-form poses of simple chains and of the UR5 zero pose.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use approx::assert_relative_eq;
use obstacle_avoidance::{JointPositions, JointStateTracker, MeshResolver, RobotModel};
use proptest::prelude::*;

type M4 = [[f64; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    let mut c = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            for k in 0..4 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}
fn ident() -> M4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}
/// URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll), written out element by element.
fn origin(xyz: [f64; 3], rpy: [f64; 3]) -> M4 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [
        [
            cy * cp,
            cy * sp * sr - sy * cr,
            cy * sp * cr + sy * sr,
            xyz[0],
        ],
        [
            sy * cp,
            sy * sp * sr + cy * cr,
            sy * sp * cr - cy * sr,
            xyz[1],
        ],
        [-sp, cp * sr, cp * cr, xyz[2]],
        [0.0, 0.0, 0.0, 1.0],
    ]
}
/// Rodrigues rotation about unit axis k by angle t.
fn rot(k: [f64; 3], t: f64) -> M4 {
    let n = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
    let (x, y, z) = (k[0] / n, k[1] / n, k[2] / n);
    let (s, c) = t.sin_cos();
    let v = 1.0 - c;
    [
        [c + x * x * v, x * y * v - z * s, x * z * v + y * s, 0.0],
        [y * x * v + z * s, c + y * y * v, y * z * v - x * s, 0.0],
        [z * x * v - y * s, z * y * v + x * s, c + z * z * v, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
}
fn trans(k: [f64; 3], d: f64) -> M4 {
    let n = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
    let mut m = ident();
    for i in 0..3 {
        m[i][3] = k[i] / n * d;
    }
    m
}

/// Brute force: root_from_link by walking up the raw URDF joints (mimics from the raw <mimic>).
fn brute_fk(robot: &urdf_rs::Robot, link: &str, q: &dyn Fn(&str) -> f64) -> M4 {
    let mut m = ident();
    let mut cur = link.to_owned();
    while let Some(j) = robot.joints.iter().find(|j| j.child.link == cur) {
        let value = match &j.mimic {
            Some(mm) => mm.multiplier.unwrap_or(1.0) * q(&mm.joint) + mm.offset.unwrap_or(0.0),
            None => q(&j.name),
        };
        let motion = match j.joint_type {
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                rot(j.axis.xyz.0, value)
            }
            urdf_rs::JointType::Prismatic => trans(j.axis.xyz.0, value),
            _ => ident(),
        };
        let t = mul(&origin(j.origin.xyz.0, j.origin.rpy.0), &motion);
        m = mul(&t, &m);
        cur = j.parent.link.clone();
    }
    m
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn load(path: &Path) -> (RobotModel, urdf_rs::Robot) {
    let res = MeshResolver::for_urdf_file(path)
        .with_package("ur_description", fixtures().join("ur_description"));
    let text = std::fs::read_to_string(path).unwrap();
    (
        RobotModel::from_urdf_str(&text, &res).unwrap(),
        urdf_rs::read_from_string(&text).unwrap(),
    )
}

fn compare(model: &RobotModel, raw: &urdf_rs::Robot, q: &JointPositions) {
    let poses = model.forward_kinematics(q);
    let value = |n: &str| q.0[model.joint_index(n).unwrap()];
    for (i, l) in model.links().iter().enumerate() {
        let b = brute_fk(raw, &l.name, &value);
        let h = poses[i].to_homogeneous();
        for r in 0..4 {
            for c in 0..4 {
                assert!(
                    (h[(r, c)] - b[r][c]).abs() < 1e-9,
                    "link {} ({r},{c}): {} vs {}",
                    l.name,
                    h[(r, c)],
                    b[r][c]
                );
            }
        }
    }
}

fn random_q(model: &RobotModel, u: &[f64]) -> JointPositions {
    let mut q = model.default_positions();
    for (k, j) in model.joints().iter().enumerate() {
        let x = u[k % u.len()];
        q.0[k] = match j.limits {
            Some((lo, hi)) => lo + x * (hi - lo),
            None => (x - 0.5) * 20.0,
        };
    }
    model.resolve_mimics(&mut q);
    q
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn telerobot_fk_matches_brute_force(u in prop::collection::vec(0.0f64..1.0, 24)) {
        let (m, raw) = load(&repo().join("urdf/fts_telerobot.urdf"));
        compare(&m, &raw, &random_q(&m, &u));
    }

    #[test]
    fn ur5_fk_matches_brute_force(u in prop::collection::vec(0.0f64..1.0, 9)) {
        let (m, raw) = load(&fixtures().join("ur5/ur5.urdf"));
        compare(&m, &raw, &random_q(&m, &u));
    }

    /// Two-link planar arm (z axes, links along x): the textbook closed form.
    #[test]
    fn planar_two_link_closed_form(q1 in -3.0f64..3.0, q2 in -3.0f64..3.0, d in 0.0f64..0.5) {
        let s = r#"<robot name="p"><link name="a"/><link name="b"/><link name="c"/><link name="tip"/><link name="slide"/>
          <joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
          <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="1.0 0 0"/><axis xyz="0 0 1"/>
            <limit lower="-3.2" upper="3.2" effort="1" velocity="1"/></joint>
          <joint name="t" type="fixed"><parent link="c"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
          <joint name="p" type="prismatic"><parent link="tip"/><child link="slide"/><axis xyz="1 0 0"/>
            <limit lower="0" upper="0.5" effort="1" velocity="1"/></joint></robot>"#;
        let m = RobotModel::from_urdf_str(s, &MeshResolver::default()).unwrap();
        let mut q = m.default_positions();
        q.0[m.joint_index("j1").unwrap()] = q1;
        q.0[m.joint_index("j2").unwrap()] = q2;
        q.0[m.joint_index("p").unwrap()] = d;
        let poses = m.forward_kinematics(&q);
        let tip = poses[m.link_index("tip").unwrap()].translation.vector;
        prop_assert!((tip.x - (q1.cos() + 0.5 * (q1 + q2).cos())).abs() < 1e-12);
        prop_assert!((tip.y - (q1.sin() + 0.5 * (q1 + q2).sin())).abs() < 1e-12);
        prop_assert!(tip.z.abs() < 1e-12);
        let sl = poses[m.link_index("slide").unwrap()].translation.vector;
        prop_assert!((sl.x - (q1.cos() + (0.5 + d) * (q1 + q2).cos())).abs() < 1e-12);
    }
}

/// UR5 zero pose from its DH parameters: ee_link at (a2 + a3, d4 + d6, d1 − d5).
#[test]
fn ur5_zero_pose_known() {
    let (m, _) = load(&fixtures().join("ur5/ur5.urdf"));
    let poses = m.forward_kinematics(&m.default_positions());
    let ee = poses[m.link_index("ee_link").unwrap()].translation.vector;
    assert_relative_eq!(ee.x, 0.425 + 0.39225, epsilon = 1e-6);
    assert_relative_eq!(ee.y, 0.10915 + 0.0823, epsilon = 1e-6);
    assert_relative_eq!(ee.z, 0.089159 - 0.09465, epsilon = 1e-6);
}

/// The scanner frames exactly as docs/architecture.md specifies.
#[test]
fn scanner_frames_match_architecture() {
    let (m, _) = load(&repo().join("urdf/fts_telerobot.urdf"));
    let poses = m.forward_kinematics(&m.default_positions());
    let s = poses[m.link_index("scanner_link").unwrap()];
    assert_relative_eq!(
        s.translation.vector,
        nalgebra::Vector3::new(0.60, 0.0, 0.45),
        epsilon = 1e-12
    );
    assert_relative_eq!(s.rotation.angle(), 0.0, epsilon = 1e-12);
    let o = poses[m.link_index("scanner_optical_frame").unwrap()];
    // optical z forward (= base +x), x right (= base -y), y down (= base -z).
    assert_relative_eq!(
        o.rotation * nalgebra::Vector3::z(),
        nalgebra::Vector3::x(),
        epsilon = 1e-12
    );
    assert_relative_eq!(
        o.rotation * nalgebra::Vector3::x(),
        -nalgebra::Vector3::y(),
        epsilon = 1e-12
    );
    assert_relative_eq!(
        o.rotation * nalgebra::Vector3::y(),
        -nalgebra::Vector3::z(),
        epsilon = 1e-12
    );
}

/// Arms are FTS-class: ~1.75 m from shoulder to finger tips, straight ahead at zero.
#[test]
fn arm_reach_at_zero() {
    let (m, _) = load(&repo().join("urdf/fts_telerobot.urdf"));
    let p = m.forward_kinematics(&m.default_positions());
    for side in ["left", "right"] {
        let mount = p[m.link_index(&format!("{side}_arm_mount")).unwrap()]
            .translation
            .vector;
        let tool = p[m.link_index(&format!("{side}_tool_frame")).unwrap()]
            .translation
            .vector;
        let reach = (tool - mount).norm();
        assert!((1.6..1.9).contains(&reach), "{side} reach {reach}");
        assert_relative_eq!(
            (tool - mount).normalize(),
            nalgebra::Vector3::x(),
            epsilon = 1e-9
        );
    }
}

#[test]
fn joint_state_merge_and_unknown_counting() {
    let (m, _) = load(&repo().join("urdf/fts_telerobot.urdf"));
    let mut t = JointStateTracker::new(&m);
    let n = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let s = t
        .update(&m, &n(&["left_elbow_pitch_joint", "bogus"]), &[0.5, 1.0])
        .unwrap();
    assert_eq!((s.applied, s.unknown), (1, 1));
    let s = t
        .update(
            &m,
            &n(&["right_elbow_pitch_joint", "left_finger_a_joint"]),
            &[-0.25, 0.02],
        )
        .unwrap();
    assert_eq!(s.applied, 2);
    let q = t.positions();
    assert_eq!(
        q.0[m.joint_index("left_elbow_pitch_joint").unwrap()],
        0.5,
        "earlier value kept"
    );
    assert_eq!(
        q.0[m.joint_index("right_elbow_pitch_joint").unwrap()],
        -0.25
    );
    assert_eq!(
        q.0[m.joint_index("left_finger_b_joint").unwrap()],
        0.02,
        "mimic follows"
    );
    let s = t
        .update(&m, &n(&["left_elbow_pitch_joint"]), &[f64::NAN])
        .unwrap();
    assert_eq!((s.applied, s.non_finite), (0, 1));
    assert_eq!(
        t.positions().0[m.joint_index("left_elbow_pitch_joint").unwrap()],
        0.5
    );
    assert!(t.update(&m, &n(&["a", "b"]), &[1.0]).is_err());
    let st = t.stats();
    assert_eq!(
        (
            st.messages,
            st.rejected_messages,
            st.unknown_names,
            st.non_finite
        ),
        (3, 1, 1, 1)
    );
    assert_eq!(t.unknown_names().collect::<Vec<_>>(), vec!["bogus"]);
    assert!(t.missing(&m).any(|j| j == "left_shoulder_roll_joint"));
}

/// Fixed and mimic joint names are ignored but never silently: each is counted per message and
/// the distinct names are remembered for the WARN; the mimic still follows its source joint.
#[test]
fn joint_state_counts_fixed_and_mimic_names() {
    let (m, _) = load(&repo().join("urdf/fts_telerobot.urdf"));
    let mut t = JointStateTracker::new(&m);
    let n = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let names = n(&[
        "left_finger_a_joint",
        "left_finger_b_joint",
        "scanner_mount_joint",
    ]);
    for k in 1..=3u64 {
        let s = t.update(&m, &names, &[0.01, 0.5, 7.0]).unwrap();
        assert_eq!((s.applied, s.dependent, s.unknown), (1, 2, 0));
        assert_eq!(t.stats().dependent_names, 2 * k, "counted per message");
    }
    assert_eq!(
        t.dependent_names().collect::<Vec<_>>(),
        vec!["left_finger_b_joint", "scanner_mount_joint"]
    );
    assert_eq!(t.dependent_names_seen(), 2);
    assert_eq!(
        t.positions().0[m.joint_index("left_finger_b_joint").unwrap()],
        0.01,
        "the mimic follows its source, not the ignored value"
    );
    // A message without them counts nothing more.
    let s = t.update(&m, &n(&["left_finger_a_joint"]), &[0.02]).unwrap();
    assert_eq!(s.dependent, 0);
    assert_eq!(t.stats().dependent_names, 6);
}
