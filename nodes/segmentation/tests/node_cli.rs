//! The `segmentation` binary's parameter handling (exits before any DDS traffic) and the
//! `segmentation_eval` command's argument errors.
#![allow(clippy::unwrap_used, missing_docs)]

use std::process::Command;

#[test]
fn out_of_range_parameter_is_refused_with_its_name() {
    let out = Command::new(env!("CARGO_BIN_EXE_segmentation"))
        .args(["--ros-args", "-p", "window_radius_px:=0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("window_radius_px") && err.contains("1..=7"),
        "{err}"
    );
}

#[test]
fn unknown_parameter_is_refused() {
    let out = Command::new(env!("CARGO_BIN_EXE_segmentation"))
        .args(["--ros-args", "-p", "bogus_m:=1.0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bogus_m"));
}

#[test]
fn eval_rejects_bad_arguments() {
    let out = Command::new(env!("CARGO_BIN_EXE_segmentation_eval"))
        .args(["--tolerance", "0.3"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--tolerance"));
    let out = Command::new(env!("CARGO_BIN_EXE_segmentation_eval"))
        .args(["--frobnicate"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}

/// `segmentation_eval` on docking_approach at t = 300 s, 96x72, with `extra` arguments.
fn eval_on_small_frame(extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_segmentation_eval"))
        .args(["--scenario", "docking_approach", "--time", "300"])
        .args(["--width", "96", "--height", "72"])
        .args(extra)
        .output()
        .unwrap()
}

/// `segmentation_eval --export` then `--external --suffix fts` scores our own exported labels:
/// the same table, line for line. A truncated label file and a missing one are refused with
/// the file's name; `--export` and `--external` together are refused.
#[test]
fn eval_scores_exported_labels_as_its_own() {
    let dir = std::env::temp_dir().join(format!("fts_seg_exchange_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let dir_s = dir.to_string_lossy().into_owned();
    let run = eval_on_small_frame;
    let own = run(&["--export", &dir_s]);
    assert!(own.status.success(), "{own:?}");
    let base = dir.join("docking_approach_300_96x72");
    for ext in [
        "points.f32",
        "truth.u16",
        "truth_normals.txt",
        "fts.labels.u16",
        "fts.normals.txt",
    ] {
        let mut p = base.as_os_str().to_owned();
        p.push(format!(".{ext}"));
        let len = std::fs::metadata(&p).unwrap().len();
        match ext {
            "points.f32" => assert_eq!(len, 96 * 72 * 12),
            "truth.u16" | "fts.labels.u16" => assert_eq!(len, 96 * 72 * 2),
            _ => {}
        }
    }
    let scored = run(&["--external", &dir_s, "--suffix", "fts"]);
    assert!(scored.status.success(), "{scored:?}");
    let table = String::from_utf8_lossy(&own.stdout);
    assert!(table.contains("docking_approach"), "{table}");
    assert_eq!(table, String::from_utf8_lossy(&scored.stdout));

    // A label file one pixel short is named with the expected size.
    let mut labels = base.as_os_str().to_owned();
    labels.push(".fts.labels.u16");
    std::fs::write(&labels, vec![0u8; 96 * 72 * 2 - 2]).unwrap();
    let short = run(&["--external", &dir_s, "--suffix", "fts"]);
    assert!(!short.status.success());
    let err = String::from_utf8_lossy(&short.stderr);
    assert!(
        err.contains("fts.labels.u16") && err.contains(&format!("expected {}", 96 * 72 * 2)),
        "{err}"
    );
    let missing = run(&["--external", &dir_s, "--suffix", "other"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("other.labels.u16"));
    let both = run(&["--export", &dir_s, "--external", &dir_s]);
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("exclude each other"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--repeat N` adds each frame's median segmentation time as a last column (and refuses to
/// time files scored with `--external`).
#[test]
fn eval_repeat_adds_the_time_column() {
    let out = eval_on_small_frame(&["--repeat", "3"]);
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    assert!(lines.next().unwrap().trim_end().ends_with("ms"), "{text}");
    let row: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    assert_eq!(row[0], "docking_approach", "{text}");
    assert_eq!(row.len(), 13, "{text}");
    let ms: f64 = row[12].parse().unwrap();
    assert!(ms > 0.0 && ms.is_finite(), "{text}");
    let both = Command::new(env!("CARGO_BIN_EXE_segmentation_eval"))
        .args(["--repeat", "3", "--external", "/nonexistent"])
        .output()
        .unwrap();
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("--repeat"));
}
