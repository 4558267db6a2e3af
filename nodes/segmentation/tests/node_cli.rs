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
