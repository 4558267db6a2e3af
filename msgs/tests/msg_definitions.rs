//! The generated `fts_msgs` types match the `.msg` files field for field: an independent reading
//! of each file (names and order only) is compared with the generated `FIELDS` tables.

use fts_msgs::msg;
use std::collections::BTreeMap;

fn field_names_from_file(name: &str) -> Vec<String> {
    let path = format!("{}/fts_msgs/msg/{name}.msg", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .map(|l| l.split_whitespace().nth(1).unwrap_or("").to_string())
        .collect()
}

#[test]
fn every_generated_type_matches_its_msg_file() {
    let generated: BTreeMap<&str, &[(&str, &str)]> = [
        ("ScanInfo", msg::ScanInfo::FIELDS),
        ("Surface", msg::Surface::FIELDS),
        ("Edge", msg::Edge::FIELDS),
        ("Vertex", msg::Vertex::FIELDS),
        ("FeatureMap", msg::FeatureMap::FIELDS),
        ("Correspondence", msg::Correspondence::FIELDS),
        ("FeaturePoint", msg::FeaturePoint::FIELDS),
        ("CandidateScore", msg::CandidateScore::FIELDS),
        ("ModelMatch", msg::ModelMatch::FIELDS),
        ("DockingState", msg::DockingState::FIELDS),
        ("LinkClearance", msg::LinkClearance::FIELDS),
        ("ObstacleReport", msg::ObstacleReport::FIELDS),
        ("TrajectoryVerdict", msg::TrajectoryVerdict::FIELDS),
    ]
    .into_iter()
    .collect();
    let mut names: Vec<&str> = msg::MESSAGE_NAMES.to_vec();
    names.sort();
    assert_eq!(
        names,
        generated.keys().copied().collect::<Vec<_>>(),
        "every .msg file is generated"
    );
    for (name, fields) in generated {
        let got: Vec<&str> = fields.iter().map(|(_, n)| *n).collect();
        assert_eq!(got, field_names_from_file(name), "{name}");
    }
}

#[test]
fn cmake_lists_every_msg_file() {
    let cmake = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fts_msgs/CMakeLists.txt"
    ))
    .expect("CMakeLists.txt");
    for name in msg::MESSAGE_NAMES {
        assert!(
            cmake.contains(&format!("\"msg/{name}.msg\"")),
            "CMakeLists.txt misses {name}"
        );
    }
}

#[test]
fn constants_and_special_fields_are_typed() {
    assert_eq!(msg::Surface::TYPE_CYLINDER, 1u8);
    assert_eq!(msg::Edge::TYPE_OCCLUDING_STEP, 2u8);
    assert_eq!(msg::LinkClearance::STATUS_COLLISION, 3u8);
    let v = msg::Vertex::default();
    assert_eq!(v.position_covariance.len(), 9);
    let s = msg::Surface {
        r#type: msg::Surface::TYPE_PLANE,
        ..Default::default()
    };
    assert_eq!(s.r#type, 0);
}
