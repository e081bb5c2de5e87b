//! Output sets, inputs and verdicts through the built binary, each command a separate process:
//! a failed, killed or concurrent render leaves one complete set; no output replaces an input;
//! hostile EXR headers are refused before anything is allocated; `compare` gives no verdict
//! without thresholds; closed pipes are quiet.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};

use common::scratch_dir;

fn refray_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run refray")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn scene_path() -> String {
    format!("{}/scenes/diffuse-plane.xml", env!("CARGO_MANIFEST_DIR"))
}

/// `render diffuse-plane.xml` at `size`×`size` with `spp`, into `out` (relative to `dir`).
fn render_args(size: u32, spp: u32, out: &str) -> Vec<String> {
    [
        "render".to_string(),
        scene_path(),
        "-D".into(),
        format!("width={size}"),
        "-D".into(),
        format!("height={size}"),
        "--spp".into(),
        spp.to_string(),
        "--threads".into(),
        "1".into(),
        "-q".into(),
        "-o".into(),
        out.into(),
    ]
    .to_vec()
}

fn render(dir: &Path, size: u32, spp: u32, out: &str) -> Output {
    let args = render_args(size, spp, out);
    refray_in(dir, &args.iter().map(String::as_str).collect::<Vec<_>>())
}

fn sha256_hex(bytes: &[u8]) -> String {
    refray::output::sha256_hex(bytes)
}

/// The bytes of `x.exr`, `x.png`, `x.json` in `dir` (None for a missing file).
fn set_bytes(dir: &Path) -> [Option<Vec<u8>>; 3] {
    ["x.exr", "x.png", "x.json"].map(|n| std::fs::read(dir.join(n)).ok())
}

/// That `dir` holds exactly one complete set: the three files, whose sidecar names the hashes
/// of the other two, and nothing else.
fn assert_consistent_set(dir: &Path, when: &str) {
    assert_eq!(listing(dir), ["x.exr", "x.json", "x.png"], "{when}");
    let [exr, png, json] = set_bytes(dir).map(Option::unwrap);
    let sidecar: serde_json::Value = serde_json::from_slice(&json).unwrap();
    assert_eq!(
        sidecar["exr_sha256"],
        sha256_hex(&exr),
        "{when}: EXR of another set"
    );
    assert_eq!(
        sidecar["png_sha256"],
        sha256_hex(&png),
        "{when}: PNG of another set"
    );
}

/// A re-render whose PNG or JSON path is taken by a directory fails before touching the
/// previous files (today's bug: the new EXR replaced the old one and was then deleted).
#[test]
fn a_blocked_re_render_keeps_the_previous_files() {
    for blocked in ["x.png", "x.json"] {
        let dir = scratch_dir(&format!("blocked-{blocked}"));
        assert!(render(&dir, 8, 1, "x.exr").status.success());
        let before = set_bytes(&dir);
        std::fs::remove_file(dir.join(blocked)).unwrap();
        std::fs::create_dir(dir.join(blocked)).unwrap();
        let run = render(&dir, 12, 1, "x.exr");
        assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
        assert!(stderr(&run).contains("is a directory"), "{}", stderr(&run));
        let after = set_bytes(&dir);
        for (k, name) in ["x.exr", "x.png", "x.json"].iter().enumerate() {
            if *name != blocked {
                assert_eq!(
                    after[k], before[k],
                    "{name} changed when {blocked} was blocked"
                );
            }
        }
        assert_eq!(listing(&dir).len(), 3, "{:?}", listing(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// A file system that refuses the write part-way (here `ulimit -f`, the file-size limit, so
/// that the EXR fits and the PNG or JSON does not or the EXR itself does not) leaves the
/// previous set whole and no temporary.
#[test]
fn a_write_refused_part_way_keeps_the_previous_set() {
    let dir = scratch_dir("fsize");
    assert!(render(&dir, 8, 1, "x.exr").status.success());
    let before = set_bytes(&dir);
    // 64×64 RGB float32 is 48 KiB of EXR: a 24 KiB limit refuses it.
    let args = render_args(64, 1, "x.exr").join(" ");
    let run = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -f 24 && exec {} {args}",
            env!("CARGO_BIN_EXE_refray")
        ))
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(stderr(&run).contains("cannot write"), "{}", stderr(&run));
    assert_eq!(set_bytes(&dir), before);
    assert_consistent_set(&dir, "after a refused write");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The stages a render stops at when `REFRAY_STOP_AT` names them (`refray::atomic::stop_point`),
/// in order, and whether the new set is in place once a SIGTERM there has been handled (the
/// handler waits for a commit in progress: a SIGTERM after the first rename leaves the new set).
const STAGES: [(&str, bool); 11] = [
    ("loaded", false),
    ("tile", false),
    ("rendered", false),
    ("locked", false),
    ("written-0", false),
    ("written-1", false),
    ("written-2", false),
    ("renamed-0", true),
    ("renamed-1", true),
    ("renamed-2", true),
    ("committed", true),
];

/// Starts a re-render into `dir` that stops at `stage` and returns once it has (it says so on
/// stderr): the moment is an event of the render, not a time.
fn stopped_at(dir: &Path, args: &[String], stage: &str) -> std::process::Child {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .current_dir(dir)
        .env(refray::atomic::STOP_AT_ENV, stage)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
    let marker = format!("refray: stopped at {stage}");
    loop {
        match lines.next() {
            Some(Ok(line)) if line == marker => break,
            Some(Ok(_)) => {}
            _ => panic!(
                "the render ended ({:?}) without stopping at {stage}",
                child.wait()
            ),
        }
    }
    // Keep the pipe open and drained: the process may write more before it ends.
    std::thread::spawn(move || for _ in lines {});
    child
}

fn signal(child: &std::process::Child, name: &str) {
    let sent = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success(), "kill -{name} failed");
}

/// The SHA-256 of the EXR in `dir`: which render's set it is (the sidecar has timings, which
/// differ from run to run).
fn exr_sha(dir: &Path) -> String {
    sha256_hex(&std::fs::read(dir.join("x.exr")).unwrap())
}

/// The set in `dir` is whole and is the one whose EXR is `previous` (or, if `new`, another).
fn assert_set_is(dir: &Path, previous: &str, new: bool, when: &str) {
    assert_consistent_set(dir, when);
    assert_eq!(
        exr_sha(dir) == previous,
        !new,
        "{when}: the {} set is not in place",
        if new { "new" } else { "previous" }
    );
}

/// SIGTERM at every stage of a re-render (loading, rendering, each temporary written, each
/// rename of the commit, after it): each time the folder holds the previous set or, once the
/// commit has begun, the new one, complete, and no temporary. The process exits with 143, or
/// with 0 when the signal came during the commit (the handler waits for it, and the render may
/// end first).
#[test]
fn a_render_terminated_at_any_stage_leaves_one_complete_set() {
    let dir = scratch_dir("sigterm");
    assert!(render(&dir, 16, 1, "x.exr").status.success());
    let previous = exr_sha(&dir);
    let args = render_args(24, 1, "x.exr");
    for (stage, new) in STAGES {
        let child = stopped_at(&dir, &args, stage);
        signal(&child, "TERM");
        let status = child.wait_with_output().unwrap().status;
        let in_commit = stage.starts_with("renamed-");
        assert!(
            status.code() == Some(143) || (in_commit && status.success()),
            "{status} after SIGTERM at {stage}"
        );
        assert_set_is(&dir, &previous, new, &format!("after SIGTERM at {stage}"));
        // Back to the previous set for the next stage.
        assert!(render(&dir, 16, 1, "x.exr").status.success());
        assert_eq!(exr_sha(&dir), previous);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// SIGKILL, which no handler sees, at every stage outside the commit: the previous set (or,
/// after the commit, the new one) is whole; the temporaries left beside it are hidden and are
/// removed by the next writer of the set. (Inside the commit a SIGKILL can leave a mixed set,
/// which the sidecar's hashes reveal: `refray::atomic`'s module doc.)
#[test]
fn a_render_killed_outside_the_commit_leaves_one_complete_set() {
    let dir = scratch_dir("sigkill");
    assert!(render(&dir, 16, 1, "x.exr").status.success());
    let previous = exr_sha(&dir);
    let args = render_args(24, 1, "x.exr");
    for (stage, new) in STAGES {
        if stage.starts_with("renamed-") {
            continue;
        }
        let child = stopped_at(&dir, &args, stage);
        signal(&child, "KILL");
        let status = child.wait_with_output().unwrap().status;
        assert_eq!(status.code(), None, "{status} after SIGKILL at {stage}");
        let when = format!("after SIGKILL at {stage}");
        let (hidden, visible): (Vec<String>, Vec<String>) = listing(&dir)
            .into_iter()
            .partition(|n| n.starts_with(".x.refray-tmp-"));
        // The temporaries written (and the one being written) before the kill.
        let written = stage
            .strip_prefix("written-")
            .map_or(0, |k| 1 + k.parse::<usize>().unwrap());
        assert_eq!(hidden.len(), written, "{when}: {hidden:?}");
        assert_eq!(visible, ["x.exr", "x.json", "x.png"], "{when}");
        let [exr, png, json] = set_bytes(&dir).map(Option::unwrap);
        let sidecar: serde_json::Value = serde_json::from_slice(&json).unwrap();
        assert_eq!(sidecar["exr_sha256"], sha256_hex(&exr), "{when}");
        assert_eq!(sidecar["png_sha256"], sha256_hex(&png), "{when}");
        assert_eq!(exr_sha(&dir) == previous, !new, "{when}: new set {new}");
        // The next writer removes what the killed one left.
        assert!(render(&dir, 16, 1, "x.exr").status.success());
        assert_consistent_set(&dir, &format!("the render after SIGKILL at {stage}"));
        assert_eq!(exr_sha(&dir), previous);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two renders of different images to one `-o` at the same time: both succeed and the folder
/// holds one of the two sets, whole.
#[test]
fn concurrent_renders_to_one_output_do_not_mix() {
    let dir = scratch_dir("concurrent");
    for round in 0..3 {
        let children: Vec<_> = [(96, 1), (64, 4)]
            .iter()
            .map(|&(size, spp)| {
                Command::new(env!("CARGO_BIN_EXE_refray"))
                    .args(render_args(size, spp, "x.exr"))
                    .current_dir(&dir)
                    .spawn()
                    .unwrap()
            })
            .collect();
        for mut c in children {
            assert!(c.wait().unwrap().success());
        }
        assert_consistent_set(&dir, &format!("round {round}"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What a killed writer left (a temporary, even one that is a link) is removed by the next
/// writer of the set, and a link's target is never written.
#[test]
fn leftovers_of_a_killed_writer_are_removed_and_links_not_followed() {
    let dir = scratch_dir("leftovers");
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "keep").unwrap();
    std::os::unix::fs::symlink(&victim, dir.join(".x.refray-tmp-1-0-x.exr")).unwrap();
    std::fs::write(dir.join(".x.refray-old-1-1-x.png"), "stale").unwrap();
    assert!(render(&dir, 8, 1, "x.exr").status.success());
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    assert_eq!(listing(&dir), ["victim.txt", "x.exr", "x.json", "x.png"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_output_replaces_an_input() {
    let dir = scratch_dir("inputs");
    // A scene file named like the sidecar.
    let scene = std::fs::read_to_string(scene_path()).unwrap();
    std::fs::write(dir.join("scene.json"), &scene).unwrap();
    let run = refray_in(&dir, &["render", "scene.json", "-o", "scene.exr", "-q"]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("is the input scene.json"),
        "{}",
        stderr(&run)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("scene.json")).unwrap(),
        scene
    );
    // The same through a link to the folder.
    std::os::unix::fs::symlink(&dir, dir.join("alias")).unwrap();
    let run = refray_in(
        &dir,
        &["render", "scene.json", "-o", "alias/scene.exr", "-q"],
    );
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert_eq!(
        std::fs::read_to_string(dir.join("scene.json")).unwrap(),
        scene
    );

    assert!(render(&dir, 8, 1, "ref.exr").status.success());
    let reference = std::fs::read(dir.join("ref.exr")).unwrap();
    std::fs::hard_link(dir.join("ref.exr"), dir.join("same.exr")).unwrap();
    for diff in ["ref.exr", "same.exr", "./alias/ref.exr"] {
        let run = refray_in(&dir, &["compare", "ref.exr", "ref.exr", "--diff", diff]);
        assert_eq!(
            run.status.code(),
            Some(2),
            "--diff {diff}: {}",
            stderr(&run)
        );
        assert!(
            stderr(&run).contains("refusing to write"),
            "{}",
            stderr(&run)
        );
    }
    let run = refray_in(
        &dir,
        &["compare", "ref.exr", "ref.exr", "--json", "ref.exr"],
    );
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert_eq!(std::fs::read(dir.join("ref.exr")).unwrap(), reference);

    // merge: the same naming rules as render, and never over a tile.
    for out in ["full.png", "full", "ref.exr"] {
        let run = refray_in(&dir, &["merge", "ref.exr", "-o", out]);
        assert_eq!(run.status.code(), Some(2), "-o {out}: {}", stderr(&run));
    }
    assert_eq!(std::fs::read(dir.join("ref.exr")).unwrap(), reference);
    assert!(!dir.join("full.png").exists() && !dir.join("full").exists());

    // references: a scene named like the manifest.
    let refs = dir.join("refs");
    std::fs::create_dir_all(refs.join("scenes")).unwrap();
    std::fs::write(refs.join("scenes/manifest.xml"), &scene).unwrap();
    let run = refray_in(&refs, &["references", "--scenes", "scenes", "-o", "scenes"]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(stderr(&run).contains("would overwrite"), "{}", stderr(&run));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Patches the first `name` box2i attribute of an EXR header to (0, 0) – (w − 1, h − 1).
fn patch_box(bytes: &mut [u8], name: &str, w: i32, h: i32) {
    let key = format!("{name}\0box2i\0");
    let at = bytes
        .windows(key.len())
        .position(|win| win == key.as_bytes())
        .expect("attribute present")
        + key.len()
        + 4;
    for (k, v) in [0i32, 0, w - 1, h - 1].iter().enumerate() {
        bytes[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
}

/// A small EXR whose header claims a huge image is refused with a message, before any
/// allocation (today `compare` aborts allocating 120 GB, and 65536² overflows).
#[test]
fn huge_header_claims_are_refused_before_allocating() {
    let dir = scratch_dir("huge");
    assert!(render(&dir, 64, 1, "small.exr").status.success());
    let small = std::fs::read(dir.join("small.exr")).unwrap();
    for (w, h, what) in [
        (100_000, 100_000, "more than refray reads"),
        (65_536, 65_536, "more than refray reads"),
        (4096, 4096, "more than its"),
    ] {
        let mut bytes = small.clone();
        patch_box(&mut bytes, "dataWindow", w, h);
        patch_box(&mut bytes, "displayWindow", w, h);
        std::fs::write(dir.join("huge.exr"), &bytes).unwrap();
        for args in [
            &["compare", "huge.exr", "small.exr"][..],
            &["compare", "small.exr", "huge.exr"][..],
            &["merge", "huge.exr", "-o", "m.exr"][..],
        ] {
            let run = refray_in(&dir, args);
            assert_eq!(
                run.status.code(),
                Some(2),
                "{w}×{h} {args:?}: {}",
                stderr(&run)
            );
            assert!(
                stderr(&run).contains(what),
                "{w}×{h} {args:?}: {}",
                stderr(&run)
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compare_gives_a_verdict_only_from_thresholds() {
    let dir = scratch_dir("verdicts");
    assert!(render(&dir, 8, 1, "a.exr").status.success());
    // The same size, a different image: another sample count.
    assert!(render(&dir, 8, 9, "b.exr").status.success());
    let none = refray_in(&dir, &["compare", "a.exr", "b.exr", "--json", "m.json"]);
    let out = String::from_utf8_lossy(&none.stdout);
    assert_eq!(none.status.code(), Some(3), "{out}");
    assert!(out.contains("no verdict") && !out.contains("pass"), "{out}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("m.json")).unwrap()).unwrap();
    assert_eq!(
        (m["pass"].clone(), m["verdict"].clone()),
        (serde_json::Value::Null, "none".into())
    );
    for nan in ["NaN", "nan"] {
        let run = refray_in(&dir, &["compare", "a.exr", "b.exr", "--max-rmse", nan]);
        assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
        assert!(
            stderr(&run).contains("NaN is not a threshold"),
            "{}",
            stderr(&run)
        );
    }
    // --max-abs 0 scales the diff so that every differing pixel shows.
    let run = refray_in(
        &dir,
        &[
            "compare",
            "a.exr",
            "b.exr",
            "--max-abs",
            "0",
            "--diff",
            "d.png",
        ],
    );
    assert_eq!(run.status.code(), Some(1));
    let diff = image_bytes(&dir.join("d.png"));
    assert!(
        diff.iter().any(|&v| v > 0),
        "the diff of differing images is black"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The decoded 8-bit pixels of a PNG.
fn image_bytes(path: &Path) -> Vec<u8> {
    image::open(path).unwrap().to_rgb8().into_raw()
}

/// A closed stdout or a full stderr loses messages but not the outputs or the exit code.
#[test]
fn closed_pipes_are_quiet() {
    let dir = scratch_dir("pipes");
    assert!(render(&dir, 8, 1, "a.exr").status.success());
    let mut child = Command::new(env!("CARGO_BIN_EXE_refray"))
        .args([
            "compare",
            "a.exr",
            "a.exr",
            "--max-abs",
            "0",
            "--json",
            "m.json",
        ])
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stderr(&out).is_empty(), "{}", stderr(&out));
    assert!(dir.join("m.json").exists());
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    for (args, code) in [
        (&["compare", "a.exr", "missing.exr"][..], 2),
        (&["render", "no-such-scene.xml", "-o", "x.exr"][..], 2),
    ] {
        let run = Command::new(env!("CARGO_BIN_EXE_refray"))
            .args(args)
            .current_dir(&dir)
            .stderr(full())
            .stdout(full())
            .status()
            .unwrap();
        assert_eq!(run.code(), Some(code), "{args:?}");
    }
    let run = Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(render_args(8, 1, "r.exr").iter().filter(|a| *a != "-q"))
        .current_dir(&dir)
        .stderr(full())
        .status()
        .unwrap();
    assert_eq!(run.code(), Some(0));
    assert!(dir.join("r.json").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A plane scene whose mesh file name is the parameter `$mesh` (default `quad.obj`), with a
/// DTD, as Mitsuba reads it.
fn write_param_scene(dir: &Path) {
    let xml = r#"<?xml version="1.0"?>
<!DOCTYPE scene [ <!ENTITY grey "0.5, 0.5, 0.5"> ]>
<scene version="3.0.0">
    <default name="mesh" value="quad.obj"/>
    <integrator type="whitted"/>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="obj">
        <string name="filename" value="$mesh"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="&grey;"/></bsdf>
    </shape>
    <emitter type="point"><point name="position" x="0" y="1" z="2"/><float name="intensity" value="10"/></emitter>
</scene>"#;
    std::fs::write(dir.join("scene.xml"), xml).unwrap();
}

#[test]
fn mesh_errors_name_the_line_or_the_directory() {
    let dir = scratch_dir("obj-errors");
    write_param_scene(&dir);
    let faces: String = (0..250).map(|_| "f 1 2 3\n").collect();
    let obj = format!("v -5 -5 -4\nv 5 -5 -4\nv 5 5 -4\n{faces}f 1 2 9\n");
    std::fs::write(dir.join("bad.obj"), obj).unwrap();
    let run = refray_in(&dir, &["render", "scene.xml", "-D", "mesh=bad.obj", "-q"]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(
        stderr(&run).contains("bad.obj:254: face vertex index 9 refers to no vertex"),
        "{}",
        stderr(&run)
    );
    std::fs::create_dir(dir.join("meshdir.obj")).unwrap();
    let run = refray_in(
        &dir,
        &["render", "scene.xml", "-D", "mesh=meshdir.obj", "-q"],
    );
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(stderr(&run).contains("is a directory"), "{}", stderr(&run));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `references` takes what `render` takes: a DTD and a `$param` file name, whose file is
/// hashed (a change of the mesh re-renders).
#[test]
fn references_accept_what_render_accepts() {
    let dir = scratch_dir("refs-params");
    std::fs::create_dir(dir.join("scenes")).unwrap();
    write_param_scene(&dir.join("scenes"));
    let quad = "v -5 -5 -4\nv 5 -5 -4\nv 5 5 -4\nv -5 5 -4\nf 1 2 3\nf 1 3 4\n";
    std::fs::write(dir.join("scenes/quad.obj"), quad).unwrap();
    let run = refray_in(&dir, &["references", "--threads", "1"]);
    assert!(run.status.success(), "{}", stderr(&run));
    let manifest = std::fs::read_to_string(dir.join("references/manifest.json")).unwrap();
    assert!(manifest.contains("quad.obj"), "{manifest}");
    std::fs::write(dir.join("scenes/quad.obj"), quad.replace("-4", "-3")).unwrap();
    let run = refray_in(&dir, &["references", "--threads", "1"]);
    assert!(
        stderr(&run).contains("scene: rendering"),
        "{}",
        stderr(&run)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `REFRAY_SIMD` sets the SIMD level of a render where `--simd` does not, and the sidecar
/// records it by its lowercase name; a name that is not a level this CPU has is an error that
/// lists the allowed ones, never ignored.
#[test]
fn refray_simd_sets_the_level_and_the_sidecar_records_it() {
    let dir = scratch_dir("simd-env");
    let args = render_args(8, 1, "x.exr");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let with_env = |value: &str, extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_refray"))
            .args(&args)
            .args(extra)
            .current_dir(&dir)
            .env("REFRAY_SIMD", value)
            .output()
            .expect("run refray")
    };
    let recorded = || {
        let json = std::fs::read(dir.join("x.json")).unwrap();
        let sidecar: serde_json::Value = serde_json::from_slice(&json).unwrap();
        sidecar["settings"]["simd"].clone()
    };
    let run = with_env("portable", &[]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert_eq!(recorded(), "portable");
    if cfg!(target_arch = "x86_64") {
        // `--simd` wins over the variable.
        let run = with_env("portable", &["--simd", "sse2"]);
        assert!(run.status.success(), "{}", stderr(&run));
        assert_eq!(recorded(), "sse2");
    }
    for bad in ["avx", "Portable", ""] {
        let run = with_env(bad, &[]);
        assert!(!run.status.success(), "REFRAY_SIMD={bad} was accepted");
        assert!(
            stderr(&run).contains("one of: portable, sse2, avx2, avx512"),
            "{}",
            stderr(&run)
        );
    }
    let missing = refray::simd::Level::ALL
        .into_iter()
        .find(|l| !l.is_available());
    if let Some(l) = missing {
        let run = with_env(refray::simd::name(l), &[]);
        assert!(!run.status.success());
        assert!(
            stderr(&run).contains("does not support it"),
            "{}",
            stderr(&run)
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Every file a scene is read from is an input, however the loader found it: no output of a
// render (EXR, PNG preview, JSON sidecar) may replace it.

/// A file of the repository's scenes.
fn repo_bytes(rel: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenes")
            .join(rel),
    )
    .unwrap()
}

/// Writes `bytes` to `dir/rel`, creating its folders.
fn put(dir: &Path, rel: &str, bytes: &[u8]) {
    let path = dir.join(rel);
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// An 8×8 scene at 1 spp: `top` (defaults, paths, includes) first, then a camera looking down
/// −z at `body`, lit by a point light at the camera.
fn small_scene(top: &str, body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
{top}
    <integrator type="whitted"/>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <sampler type="stratified"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
{body}
    <emitter type="point"><point name="position" value="0, 0, 0"/><rgb name="intensity" value="1"/></emitter>
</scene>
"#
    )
}

/// A plane at z = −3 whose reflectance is the bitmap `filename`.
fn textured_plane(filename: &str) -> String {
    format!(
        r#"    <shape type="rectangle">
        <transform name="to_world"><scale value="3"/><translate z="-3"/></transform>
        <bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{filename}"/></texture></bsdf>
    </shape>"#
    )
}

/// A mesh shape of type `kind` read from `filename`, in front of the camera.
fn mesh_shape(kind: &str, filename: &str) -> String {
    format!(
        r#"    <shape type="{kind}">
        <string name="filename" value="{filename}"/>
        <transform name="to_world"><translate z="-6"/></transform>
    </shape>"#
    )
}

/// A cube in front of the camera.
fn cube() -> String {
    mesh_shape("cube", "").replace("<string name=\"filename\" value=\"\"/>", "")
}

/// A bitmap's content for a file named `*.ext`: an image refray reads whatever the name.
fn texture_bytes() -> Vec<u8> {
    repo_bytes("textures/tiles.png")
}

/// One way a scene finds a file: `setup` writes the scene and its files into a folder for an
/// input named `*.ext` and returns the render's arguments (scene and `-D`s) and the input's
/// path relative to the folder (the working directory of the render).
struct FoundBy {
    how: &'static str,
    /// The extensions the input may have (the outputs `stem.exr`, `.png`, `.json` it can meet).
    exts: &'static [&'static str],
    setup: fn(&Path, &str) -> (Vec<String>, String),
}

const EXR_PNG_JSON: &[&str] = &["exr", "png", "json"];

fn scene_arg(dir: &Path, rel: &str, text: &str) -> Vec<String> {
    put(dir, rel, text.as_bytes());
    vec![rel.to_string()]
}

const FOUND_BY: &[FoundBy] = &[
    FoundBy {
        how: "the scene file itself",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("scene.{ext}");
            let args = scene_arg(dir, &input, &small_scene("", &cube()));
            (args, input)
        },
    },
    FoundBy {
        how: "a bitmap beside the scene",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("tex.{ext}");
            put(dir, &input, &texture_bytes());
            let args = scene_arg(dir, "scene.xml", &small_scene("", &textured_plane(&input)));
            (args, input)
        },
    },
    FoundBy {
        how: "a bitmap by its absolute name",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("abs/tex.{ext}");
            put(dir, &input, &texture_bytes());
            let name = dir.join(&input).display().to_string();
            let args = scene_arg(dir, "scene.xml", &small_scene("", &textured_plane(&name)));
            (args, input)
        },
    },
    FoundBy {
        how: "a bitmap found through <path>",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("textures/tex.{ext}");
            put(dir, &input, &texture_bytes());
            let text = small_scene(
                r#"    <path value="textures"/>"#,
                &textured_plane(&format!("tex.{ext}")),
            );
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a bitmap named in a file included by an included file",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("textures/tex.{ext}");
            put(dir, &input, &texture_bytes());
            put(
                dir,
                "parts/a.xml",
                br#"<scene version="3.0.0"><include filename="b.xml"/></scene>"#,
            );
            let b = format!(
                "<scene version=\"3.0.0\">{}</scene>",
                textured_plane(&input)
            );
            put(dir, "parts/b.xml", b.as_bytes());
            let text = small_scene(r#"    <include filename="parts/a.xml"/>"#, "");
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "an included file",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("part.{ext}");
            let part = format!("<scene version=\"3.0.0\">{}</scene>", cube());
            put(dir, &input, part.as_bytes());
            let text = small_scene(&format!("    <include filename=\"{input}\"/>"), "");
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a bitmap named by chained <default>s",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("textures/tex.{ext}");
            put(dir, &input, &texture_bytes());
            let top = format!(
                "    <default name=\"d\" value=\"textures\"/>\n    \
                 <default name=\"f\" value=\"$d/tex.{ext}\"/>"
            );
            let text = small_scene(&top, &textured_plane("$f"));
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a bitmap named by -D",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("textures/tex.{ext}");
            put(dir, &input, &texture_bytes());
            put(dir, "other.png", &texture_bytes());
            let top = r#"    <default name="f" value="other.png"/>"#;
            let mut args = scene_arg(dir, "scene.xml", &small_scene(top, &textured_plane("$f")));
            args.extend(["-D".to_string(), format!("f={input}")]);
            (args, input)
        },
    },
    FoundBy {
        how: "a bitmap found in the working directory",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("tex.{ext}");
            put(dir, &input, &texture_bytes());
            let text = small_scene("", &textured_plane(&input));
            (scene_arg(dir, "scenes/scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "an envmap found through <path>",
        exts: &["exr", "png"],
        setup: |dir, ext| {
            let input = format!("env/sky.{ext}");
            let bytes = if ext == "exr" {
                repo_bytes("textures/sky.exr")
            } else {
                texture_bytes()
            };
            put(dir, &input, &bytes);
            let body = format!(
                "    <emitter type=\"envmap\"><string name=\"filename\" value=\"sky.{ext}\"/></emitter>"
            );
            let text = small_scene(r#"    <path value="env"/>"#, &body);
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a spot light's texture named in an included file",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("spot.{ext}");
            put(dir, &input, &texture_bytes());
            let lights = format!(
                "<scene version=\"3.0.0\"><emitter type=\"spot\">\
                 <texture type=\"bitmap\" name=\"texture\"><string name=\"filename\" value=\"{input}\"/></texture>\
                 </emitter></scene>"
            );
            put(dir, "lights/spot.xml", lights.as_bytes());
            let text = small_scene(r#"    <include filename="lights/spot.xml"/>"#, &cube());
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a PLY mesh",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("meshes/m.{ext}");
            put(dir, &input, &repo_bytes("meshes/blob.ply"));
            let text = small_scene("", &mesh_shape("ply", &input));
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "an OBJ mesh",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("meshes/m.{ext}");
            put(dir, &input, &repo_bytes("meshes/prism.obj"));
            let text = small_scene("", &mesh_shape("obj", &input));
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a serialized mesh",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            let input = format!("meshes/m.{ext}");
            put(dir, &input, &repo_bytes("meshes/two-shapes.serialized"));
            let text = small_scene("", &mesh_shape("serialized", &input));
            (scene_arg(dir, "scene.xml", &text), input)
        },
    },
    FoundBy {
        how: "a spectrum file, through a link",
        exts: EXR_PNG_JSON,
        setup: |dir, ext| {
            // The scene names `ball.spd`, a link to the data in `ball.EXT`.
            let input = format!("spectra/ball.{ext}");
            put(dir, &input, &repo_bytes("spectra/ball.spd"));
            std::os::unix::fs::symlink(format!("ball.{ext}"), dir.join("spectra/ball.spd"))
                .unwrap();
            let body = r#"    <shape type="sphere"><point name="center" value="0, 0, -4"/>
        <bsdf type="diffuse"><spectrum name="reflectance" filename="spectra/ball.spd"/></bsdf>
    </shape>"#;
            (scene_arg(dir, "scene.xml", &small_scene("", body)), input)
        },
    },
];

/// Every file under `dir` with its bytes (a link: its target), by path relative to `dir`.
fn tree(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let path = e.unwrap().path();
            let rel = path.strip_prefix(dir).unwrap().display().to_string();
            let meta = std::fs::symlink_metadata(&path).unwrap();
            if meta.is_symlink() {
                let target = std::fs::read_link(&path).unwrap();
                out.insert(rel, target.as_os_str().as_encoded_bytes().to_vec());
            } else if meta.is_dir() {
                out.insert(rel + "/", Vec::new());
                todo.push(path);
            } else {
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

/// For every way a scene finds a file and every output that can meet it: the scene renders into
/// a folder of its own, and that sidecar lists the input with its SHA-256; then `render -o` over
/// the input is refused before anything is written, naming it, and every file stays as it was.
#[test]
fn no_output_replaces_an_input_however_it_was_found() {
    let mut failures = Vec::new();
    for case in FOUND_BY {
        for ext in case.exts {
            let dir = scratch_dir(&format!("found-{ext}-{}", case.how.replace(' ', "-")));
            let (args, input) = (case.setup)(&dir, ext);
            let stem = input.strip_suffix(&format!(".{ext}")).unwrap();
            let out = format!("{stem}.exr");
            let what = format!("{} ({input}, -o {out})", case.how);
            std::fs::create_dir(dir.join("out")).unwrap();
            let bytes = std::fs::read(dir.join(&input)).unwrap();

            let mut elsewhere = vec!["render", "-q", "--threads", "1", "-o", "out/r.exr"];
            elsewhere.extend(args.iter().map(String::as_str));
            let run = refray_in(&dir, &elsewhere);
            if run.status.success() {
                let sidecar: serde_json::Value =
                    serde_json::from_slice(&std::fs::read(dir.join("out/r.json")).unwrap())
                        .unwrap();
                let want = std::fs::canonicalize(dir.join(&input)).unwrap();
                let listed = sidecar["inputs"].as_array().is_some_and(|inputs| {
                    inputs.iter().any(|i| {
                        let path = dir.join(i["path"].as_str().unwrap_or_default());
                        std::fs::canonicalize(path).is_ok_and(|p| p == want)
                            && i["sha256"] == sha256_hex(&bytes)
                    })
                });
                if !listed {
                    failures.push(format!(
                        "{what}: the sidecar does not list it: {}",
                        sidecar["inputs"]
                    ));
                }
            } else {
                failures.push(format!(
                    "{what}: the scene does not render: {}",
                    stderr(&run)
                ));
            }

            let before = tree(&dir);
            let mut over = vec!["render", "-q", "--threads", "1", "-o", &out];
            over.extend(args.iter().map(String::as_str));
            let run = refray_in(&dir, &over);
            let err = stderr(&run);
            if run.status.code() == Some(0) {
                failures.push(format!("{what}: rendered over it (rc 0)"));
            } else if !err.contains("refusing to write") || !err.contains(&format!("{stem}.")) {
                failures.push(format!("{what}: refused, but not as an input: {err}"));
            }
            if tree(&dir) != before {
                failures.push(format!("{what}: the folder changed"));
            }
            std::fs::remove_dir_all(&dir).unwrap();
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// An output name that is a symbolic or hard link to an input found through `<path>` is that
/// input: refused, and nothing changes.
#[test]
fn an_output_that_is_a_link_to_an_input_is_refused() {
    let dir = scratch_dir("output-links");
    put(&dir, "textures/tex.png", &texture_bytes());
    let text = small_scene(
        r#"    <path value="textures"/>"#,
        &textured_plane("tex.png"),
    );
    put(&dir, "scene.xml", text.as_bytes());
    std::fs::create_dir(dir.join("links")).unwrap();
    std::os::unix::fs::symlink("../textures/tex.png", dir.join("links/soft.png")).unwrap();
    std::fs::hard_link(dir.join("textures/tex.png"), dir.join("links/hard.json")).unwrap();
    let before = tree(&dir);
    for out in ["links/soft.exr", "links/hard.exr"] {
        let run = refray_in(&dir, &["render", "-q", "scene.xml", "-o", out]);
        assert_eq!(run.status.code(), Some(2), "-o {out}: {}", stderr(&run));
        assert!(
            stderr(&run).contains("textures/tex.png"),
            "-o {out}: {}",
            stderr(&run)
        );
        assert_eq!(tree(&dir), before, "-o {out}");
    }
    assert!(
        refray_in(&dir, &["render", "-q", "scene.xml", "-o", "links/r.exr"])
            .status
            .success()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
