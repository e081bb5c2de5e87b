//! The `references`, `compare` and `merge` subcommands, run through the built binary.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn refray(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("refray runs")
}

/// A fresh scratch directory with a `scenes/meshes` folder.
fn scratch(name: &str) -> PathBuf {
    let dir = common::scratch_dir(name);
    std::fs::create_dir_all(dir.join("scenes/meshes")).unwrap();
    dir
}

/// A small diffuse plane with a mesh file, so that a change of the mesh is seen too.
fn write_scene(dir: &Path, reflectance: &str) {
    let xml = format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 0" target="0, 0, -1" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm"><integer name="width" value="24"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="obj">
        <string name="filename" value="meshes/quad.obj"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{reflectance}"/></bsdf>
    </shape>
    <emitter type="point"><point name="position" x="0" y="1" z="-2"/><float name="intensity" value="10"/></emitter>
</scene>"#
    );
    std::fs::write(dir.join("scenes/plane.xml"), xml).unwrap();
}

fn write_mesh(dir: &Path, z: f32) {
    let obj = format!("v -5 -5 {z}\nv 5 -5 {z}\nv 5 5 {z}\nv -5 5 {z}\nf 1 2 3\nf 1 3 4\n");
    std::fs::write(dir.join("scenes/meshes/quad.obj"), obj).unwrap();
}

/// A scratch directory holding the grey plane scene and its mesh.
fn plane_dir(name: &str) -> PathBuf {
    let dir = scratch(name);
    write_scene(&dir, "0.5, 0.5, 0.5");
    write_mesh(&dir, -4.0);
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn references_render_only_what_changed() {
    let dir = plane_dir("refs");
    let first = refray(&["references", "--threads", "2"], &dir);
    assert!(first.status.success(), "{}", stderr(&first));
    assert!(
        stderr(&first).contains("plane: rendering"),
        "{}",
        stderr(&first)
    );
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("references/manifest.json")).unwrap(),
    )
    .unwrap();
    let entry = &manifest["scenes"]["plane"];
    assert_eq!(entry["exr"], "plane.exr");
    assert_eq!(entry["validation"]["verdict"], "not validated");
    assert_eq!(
        entry["inputs"].as_array().unwrap().len(),
        2,
        "the scene and its mesh: {entry}"
    );
    assert!(dir.join("references/plane.exr").exists());

    let again = refray(&["references"], &dir);
    assert!(
        stderr(&again).contains("plane: up to date"),
        "{}",
        stderr(&again)
    );

    write_mesh(&dir, -3.0); // only the mesh changes
    let changed = refray(&["references"], &dir);
    assert!(
        stderr(&changed).contains("plane: rendering"),
        "{}",
        stderr(&changed)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compare_exit_codes_follow_the_thresholds() {
    let dir = scratch("compare");
    write_mesh(&dir, -4.0);
    write_scene(&dir, "0.5, 0.5, 0.5");
    assert!(
        refray(&["render", "scenes/plane.xml", "-o", "a.exr", "-q"], &dir)
            .status
            .success()
    );
    write_scene(&dir, "0.5, 0.5, 0.55");
    assert!(
        refray(&["render", "scenes/plane.xml", "-o", "b.exr", "-q"], &dir)
            .status
            .success()
    );

    let same = refray(&["compare", "a.exr", "a.exr", "--max-abs", "0"], &dir);
    assert_eq!(same.status.code(), Some(0), "{}", stderr(&same));
    let differ = refray(
        &[
            "compare",
            "b.exr",
            "a.exr",
            "--max-rel-mse",
            "1e-6",
            "--diff",
            "d.png",
            "--json",
            "m.json",
        ],
        &dir,
    );
    assert_eq!(differ.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&differ.stdout).contains("FAIL: rel_mse"));
    assert!(dir.join("d.png").exists());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m.json")).unwrap()).unwrap();
    assert_eq!(m["pass"], false);
    assert!(m["metrics"]["max_abs"].as_f64().unwrap() > 0.0);
    let loose = refray(&["compare", "b.exr", "a.exr", "--max-rel-mse", "1"], &dir);
    assert_eq!(loose.status.code(), Some(0));

    // A crop (of the scene of b.exr) is compared where it lies in the full image: there it is
    // the same, bit for bit.
    assert!(
        refray(
            &[
                "render",
                "scenes/plane.xml",
                "-o",
                "c.exr",
                "-q",
                "--crop",
                "0,0,8,8"
            ],
            &dir
        )
        .status
        .success()
    );
    let crop = refray(&["compare", "c.exr", "b.exr", "--max-abs", "0"], &dir);
    let out = String::from_utf8_lossy(&crop.stdout);
    assert_eq!(crop.status.code(), Some(0), "{out}{}", stderr(&crop));
    assert!(
        out.contains("compared the 8×8 pixels at (0, 0) that both images cover, of 24×16"),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn merge_rejects_gaps_and_rebuilds_the_full_image() {
    let dir = scratch("merge");
    write_mesh(&dir, -4.0);
    write_scene(&dir, "0.5, 0.5, 0.5");
    assert!(
        refray(
            &["render", "scenes/plane.xml", "-o", "full.exr", "-q"],
            &dir
        )
        .status
        .success()
    );
    for (name, crop) in [("t0.exr", "0,0,24,9"), ("t1.exr", "0,9,24,7")] {
        assert!(
            refray(
                &[
                    "render",
                    "scenes/plane.xml",
                    "-o",
                    name,
                    "-q",
                    "--crop",
                    crop
                ],
                &dir
            )
            .status
            .success()
        );
    }
    let gap = refray(&["merge", "t0.exr", "-o", "m.exr"], &dir);
    assert_eq!(gap.status.code(), Some(2));
    assert!(stderr(&gap).contains("uncovered"), "{}", stderr(&gap));
    assert!(!dir.join("m.exr").exists());
    assert!(
        refray(&["merge", "t0.exr", "t1.exr", "-o", "m.exr"], &dir)
            .status
            .success()
    );
    let exact = refray(&["compare", "m.exr", "full.exr", "--max-abs", "0"], &dir);
    assert_eq!(
        exact.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&exact.stdout)
    );
    let outside = refray(
        &[
            "render",
            "scenes/plane.xml",
            "-o",
            "x.exr",
            "-q",
            "--crop",
            "20,0,8,8",
        ],
        &dir,
    );
    assert!(
        !outside.status.success() && stderr(&outside).contains("reaches outside the 24×16 image")
    );
    assert!(!dir.join("x.exr").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A manifest that cannot be read as this version's is an error that names it: before schema
/// versions, such a manifest was silently dropped and every reference rendered again.
#[test]
fn a_corrupt_or_foreign_manifest_is_a_loud_error() {
    let dir = plane_dir("bad-manifest");
    std::fs::create_dir_all(dir.join("references")).unwrap();
    let manifest = dir.join("references/manifest.json");
    let version = refray::conventions::get().schema_version.reference_manifest;
    for (text, says) in [
        ("{\"scenes\": {", "not valid JSON"),
        ("{\"scenes\": {}}", "no schema_version"),
        (
            "{\"schema_version\": 999, \"scenes\": {}}",
            "schema_version 999",
        ),
        (
            &format!("{{\"schema_version\": {version}, \"scenes\": {{\"plane\": 3}}}}"),
            "does not match",
        ),
    ] {
        std::fs::write(&manifest, text).unwrap();
        let run = refray(&["references"], &dir);
        let err = stderr(&run);
        assert!(!run.status.success(), "{text}: {err}");
        assert!(
            err.contains("manifest.json") && err.contains(says),
            "{text}: {err}"
        );
        assert!(
            !dir.join("references/plane.exr").exists(),
            "{text}: nothing rendered"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Verdicts come from a validation summary of the current schema; another version is refused.
#[test]
fn validation_verdicts_need_the_summary_schema() {
    let dir = plane_dir("summary");
    let version = refray::conventions::get().schema_version.validation_summary;
    let summary = |v: u32| {
        format!(
            r#"{{"schema_version": {v}, "mode": "quick", "scenes": [{{"name": "plane",
            "width": 24, "height": 16, "spp": 4, "checks": [{{"name": "refray-exact",
            "passed": true, "detail": "ignored"}}]}}]}}"#
        )
    };
    std::fs::write(dir.join("summary.json"), summary(version + 1)).unwrap();
    let refused = refray(&["references", "--validation", "summary.json"], &dir);
    assert!(!refused.status.success());
    assert!(
        stderr(&refused).contains("summary.json")
            && stderr(&refused).contains(&format!("schema_version {}", version + 1)),
        "{}",
        stderr(&refused)
    );
    std::fs::write(dir.join("summary.json"), summary(version)).unwrap();
    let run = refray(&["references", "--validation", "summary.json"], &dir);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest: refray::references::Manifest = serde_json::from_str(
        &std::fs::read_to_string(dir.join("references/manifest.json")).unwrap(),
    )
    .unwrap();
    let v = &manifest.scenes["plane"].validation;
    assert_eq!((v.verdict.as_str(), v.width), ("pass", Some(24)));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The hash covers every file the loader read, however it was found: a bitmap found through a
/// `<path>` and named in an included file re-renders the scene when it changes, and the
/// manifest lists the scene, the included file and the bitmap; an input that is the manifest
/// is refused before anything is rendered.
#[test]
fn references_hash_every_file_the_scene_was_read_from() {
    let dir = scratch("refs-inputs");
    let texture = |value: u8| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/textures/tiles.png");
        let img = image::open(path).unwrap().to_rgb8();
        let mut img = img.clone();
        img.get_pixel_mut(0, 0).0 = [value, value, value];
        img.save(dir.join("scenes/textures/tex.png")).unwrap();
    };
    std::fs::create_dir_all(dir.join("scenes/textures")).unwrap();
    std::fs::create_dir_all(dir.join("scenes/parts")).unwrap();
    texture(10);
    // Not a scene of the folder: a part in a folder of its own.
    std::fs::write(
        dir.join("scenes/parts/part.xml"),
        r#"<scene version="3.0.0"><shape type="rectangle">
        <transform name="to_world"><scale value="3"/><translate z="-3"/></transform>
        <bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="tex.png"/></texture></bsdf>
    </shape></scene>"#,
    )
    .unwrap();
    let scene = |include: &str| {
        format!(
            r#"<scene version="3.0.0">
    <path value="textures"/>
    <include filename="{include}"/>
    <integrator type="whitted"/>
    <sensor type="perspective">
        <sampler type="stratified"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" value="0, 0, 0"/><float name="intensity" value="1"/></emitter>
</scene>"#
        )
    };
    std::fs::write(dir.join("scenes/room.xml"), scene("parts/part.xml")).unwrap();
    let run = || refray(&["references", "--threads", "1"], &dir);
    let first = run();
    assert!(
        stderr(&first).contains("room: rendering"),
        "{}",
        stderr(&first)
    );
    let manifest: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("references/manifest.json")).unwrap(),
    )
    .unwrap();
    let inputs: Vec<String> = manifest["scenes"]["room"]["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| {
            let p = std::fs::canonicalize(dir.join(i["path"].as_str().unwrap())).unwrap();
            p.strip_prefix(std::fs::canonicalize(&dir).unwrap())
                .unwrap()
                .display()
                .to_string()
        })
        .collect();
    assert_eq!(
        inputs,
        [
            "scenes/room.xml",
            "scenes/parts/part.xml",
            "scenes/textures/tex.png"
        ]
    );
    let again = run();
    assert!(
        stderr(&again).contains("room: up to date"),
        "{}",
        stderr(&again)
    );
    texture(200);
    let changed = run();
    assert!(
        stderr(&changed).contains("room: rendering"),
        "{}",
        stderr(&changed)
    );

    // A scene that includes the manifest (as XML it would load) is refused, the manifest kept.
    let before = std::fs::read(dir.join("references/manifest.json")).unwrap();
    std::fs::write(
        dir.join("references/manifest.json"),
        r#"<scene version="3.0.0"/>"#,
    )
    .unwrap();
    std::fs::write(
        dir.join("scenes/room.xml"),
        scene("../references/manifest.json"),
    )
    .unwrap();
    let refused = run();
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("manifest.json"),
        "{}",
        stderr(&refused)
    );
    assert_eq!(
        std::fs::read(dir.join("references/manifest.json")).unwrap(),
        br#"<scene version="3.0.0"/>"#
    );
    drop(before);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn references_write_margin_maps_when_asked_and_re_render_for_them() {
    let dir = plane_dir("refs-margins");
    let run = |extra: &[&str]| {
        let mut args = vec!["references", "--output", "refs"];
        args.extend_from_slice(extra);
        let o = refray(&args, &dir);
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    run(&[]);
    let exr = dir.join("refs/plane.exr");
    assert!(
        refray::output::read_exr_channel(&exr, "margin")
            .unwrap()
            .is_none()
    );
    // Asking for maps is a change of settings: the set is rendered again, with them.
    let err = run(&["--margins"]);
    assert!(err.contains("1 scene(s) rendered"), "{err}");
    let map = refray::output::read_exr_channel(&exr, "margin")
        .unwrap()
        .expect("a map");
    assert_eq!(map.len(), 24 * 16);
    assert!(map.iter().all(|m| (0.0..=1e-3).contains(m)));
}
