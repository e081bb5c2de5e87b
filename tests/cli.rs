//! The `refray render` command line, run as a separate process: exit codes, messages, and that a
//! failed render leaves no output file behind.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::scratch_dir;

fn refray(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run refray")
}

/// The names of the entries of `dir`.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn a_bad_scene_fails_with_its_location_and_writes_nothing() {
    let dir = scratch_dir("bad-scene");
    let scene = dir.join("bad.xml");
    std::fs::write(
        &scene,
        "<scene version=\"3.0.0\">\n    <shape type=\"cube_of_doom\"/>\n</scene>\n",
    )
    .unwrap();
    let out = dir.join("bad.exr");
    let run = refray(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    assert!(
        stderr.contains("bad.xml:2:5") && stderr.contains("unsupported shape type"),
        "{stderr}"
    );
    assert_eq!(listing(&dir), ["bad.xml"], "no output may be written");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_scene_file_fails_and_writes_nothing() {
    let dir = scratch_dir("missing-scene");
    let out = dir.join("x.exr");
    let missing = dir.join("no-such-scene.xml");
    let run = refray(&[
        "render",
        missing.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains("cannot read the scene file"), "{stderr}");
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// When an output (here the PNG, whose path is taken by a directory) cannot be written, none
/// is: the set is refused before anything is written.
#[test]
fn a_render_that_fails_to_write_its_outputs_leaves_none_behind() {
    let dir = scratch_dir("blocked-png");
    std::fs::create_dir(dir.join("x.png")).unwrap();
    let out = dir.join("x.exr");
    let run = refray(&[
        "render",
        "scenes/diffuse-plane.xml",
        "-D",
        "width=8",
        "-D",
        "height=8",
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains("x.png"), "{stderr}");
    assert_eq!(listing(&dir), ["x.png"], "the EXR must be removed");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(feature = "embree")]
#[test]
fn accel_embree_renders_and_reports_its_speed() {
    let dir = scratch_dir("embree");
    let out = dir.join("seed.exr");
    let run = refray(&[
        "render",
        "scenes/seed-room.xml",
        "-D",
        "width=48",
        "-D",
        "height=32",
        "--spp",
        "1",
        "-o",
        out.to_str().unwrap(),
        "--accel",
        "embree",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "stderr: {stderr}");
    assert!(stderr.contains("Mrays/s"), "{stderr}");
    assert_eq!(listing(&dir), ["seed.exr", "seed.json", "seed.png"]);
    let sidecar = std::fs::read_to_string(dir.join("seed.json")).unwrap();
    assert!(sidecar.contains("\"accel\": \"embree\""), "{sidecar}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn classic_primitive_tests_are_recorded_and_refused_for_embree() {
    let dir = scratch_dir("methods");
    let out = dir.join("seed.exr");
    let args = |extra: &[&'static str]| {
        let mut a = vec![
            "render",
            "scenes/seed-room.xml",
            "-D",
            "width=24",
            "-D",
            "height=16",
            "--spp",
            "1",
            "-q",
            "-o",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |a: Vec<String>| refray(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let ok = run(args(&[
        "--sphere",
        "quadratic",
        "--triangle",
        "moller-trumbore",
    ]));
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let sidecar = std::fs::read_to_string(dir.join("seed.json")).unwrap();
    assert!(sidecar.contains("\"sphere\": \"quadratic\""), "{sidecar}");
    assert!(
        sidecar.contains("\"triangle\": \"moller-trumbore\""),
        "{sidecar}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::create_dir_all(&dir).unwrap();
    let refused = run(args(&[
        "--triangle",
        "moller-trumbore",
        "--accel",
        "embree",
    ]));
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("need a native intersector"), "{stderr}");
    assert!(listing(&dir).is_empty(), "{:?}", listing(&dir));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What ships is what is validated: only a build with the `mutations` feature knows the
/// deliberate errors of the validation suite.
#[cfg(not(feature = "mutations"))]
#[test]
fn a_default_build_refuses_mutations() {
    let dir = scratch_dir("no-mutate");
    let out = dir.join("seed.exr");
    let run = refray(&[
        "render",
        "scenes/diffuse-plane.xml",
        "-D",
        "width=8",
        "-D",
        "height=8",
        "--mutate",
        "no_eta2",
        "-o",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains("--mutate"), "{stderr}");
    assert!(listing(&dir).is_empty());
}
