//! `--accel embree` in a refray built without the `embree` feature: a clear error and a
//! non-zero exit, before anything is rendered or written.
#![cfg(not(feature = "embree"))]

mod common;

use std::process::Command;

#[test]
fn accel_embree_without_the_feature_is_a_clear_error() {
    let dir = common::scratch_dir("no-embree");
    let out = dir.join("e.exr");
    let run = Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(["render", "scenes/seed-room.xml", "-o"])
        .arg(&out)
        .args(["--accel", "embree"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run refray");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    assert!(
        stderr.contains("built without Embree support")
            && stderr.contains("--features embree")
            && stderr.contains("--accel bvh"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        0,
        "nothing may be written"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
