//! Hostile input: every resource a scene or a flag can ask for is bounded, and refused with a
//! clear error before it is spent; nothing non-finite reaches an image. Each test is one class
//! of input that used to abort, hang, overflow or write a wrong image with exit code 0.

mod common;

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use common::scratch_dir;
use refray::accel::brute::Brute;
use refray::integrator::{RayCounts, Robust, Whitted};
use refray::limits;
use refray::scene::xml;

fn refray(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run refray")
}

/// A scene: `max_depth`, a `size`² film at 1 spp, a camera at the origin looking down −z (into
/// what `body` puts around it), and one point light.
fn scene(max_depth: u32, size: u32, body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"><integer name="max_depth" value="{max_depth}"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 0" target="0.3, 0.2, -1" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="{size}"/><integer name="height" value="{size}"/><rfilter type="box"/></film>
    </sensor>
{body}
    <emitter type="point"><point name="position" value="0, 1, 0"/><rgb name="intensity" value="1"/></emitter>
</scene>
"#
    )
}

/// A closed mirror: a sphere of radius 3 about the camera, its normals turned inwards, so that
/// every camera ray bounces until `max_depth`.
const MIRROR_SPHERE: &str = r#"    <shape type="sphere">
        <float name="radius" value="3"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="conductor"><string name="material" value="none"/></bsdf>
    </shape>"#;

/// A glass sphere in front of the camera, inside [`MIRROR_SPHERE`]: every path that meets it
/// splits in two.
const GLASS_IN_MIRRORS: &str = r#"    <shape type="sphere">
        <float name="radius" value="3"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="conductor"><string name="material" value="none"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" value="0.3, 0.2, -1.5"/>
        <float name="radius" value="0.5"/>
        <bsdf type="dielectric"/>
    </shape>"#;

/// Writes `text` as `name` in a fresh directory and renders it with `extra` arguments; returns
/// the run, its stderr and the directory.
fn render(test: &str, text: &str, extra: &[&str]) -> (Output, String, std::path::PathBuf) {
    let dir = scratch_dir(test);
    let path = dir.join("scene.xml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out.exr");
    let mut args = vec![
        "render",
        path.to_str().unwrap(),
        "-q",
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let run = refray(&args);
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    (run, stderr, dir)
}

/// How long [`render_within`] waits before it calls a render hung: a watchdog, so that an input
/// that runs for ever fails the test instead of blocking the suite, far above what the renders
/// it guards take on a slow, loaded machine. What these tests check of the work is counted
/// ([`assert_estimate_bounded`]), not timed.
const WATCHDOG: Duration = Duration::from_secs(600);

/// [`render`], killed (and the test failed) if it has not ended after [`WATCHDOG`]: for inputs
/// that used to run for ever.
fn render_within(test: &str, text: &str, extra: &[&str]) -> (Output, String, std::path::PathBuf) {
    let limit = WATCHDOG;
    let dir = scratch_dir(test);
    let path = dir.join("scene.xml");
    std::fs::write(&path, text).unwrap();
    let out = dir.join("out.exr");
    let mut child = Command::new(env!("CARGO_BIN_EXE_refray"))
        .args([
            "render",
            path.to_str().unwrap(),
            "-q",
            "-o",
            out.to_str().unwrap(),
        ])
        .args(extra)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run refray");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{test}: still rendering after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let run = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr).into_owned();
    (run, stderr, dir)
}

/// Asserts that the run failed with exit code 2, an error containing every one of `needles`,
/// and no output beside the scene.
fn assert_refused(run: &Output, stderr: &str, dir: &Path, needles: &[&str]) {
    assert_eq!(run.status.code(), Some(2), "stderr: {stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    }
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(files, ["scene.xml"], "a refused render writes nothing");
}

fn sidecar(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("out.json")).unwrap()).unwrap()
}

// 1. Recursion -------------------------------------------------------------------------------

/// One bounce is one level of recursion: 5000 of them overflowed the 2 MiB default stack and
/// aborted the process. The render threads' stacks are now sized from `max_depth`.
#[test]
fn a_closed_mirror_at_depth_5000_renders() {
    let (run, stderr, dir) = render("mirror-5000", &scene(5000, 4, MIRROR_SPHERE), &[]);
    assert_eq!(run.status.code(), Some(0), "stderr: {stderr}");
    let json = sidecar(&dir);
    // 16 camera rays, each bouncing 5000 times.
    assert_eq!(json["stats"]["rays"]["specular"], 16 * 5000);
    assert_eq!(json["work_estimate"]["projected_rays"], 16 * 5001);
    assert_eq!(json["work_estimate"]["extrapolated"], false);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn max_depth_past_the_limit_is_refused_at_its_line() {
    let depth = limits::MAX_DEPTH + 1;
    let (run, stderr, dir) = render("depth-limit", &scene(depth, 4, MIRROR_SPHERE), &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &[
            "scene.xml:2:",
            &format!(
                "max_depth {depth} exceeds refray's limit of {}",
                limits::MAX_DEPTH
            ),
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

// 2. Exponential work ------------------------------------------------------------------------

/// That the estimate a refusal reports in `stderr` stayed within its own budget: at most
/// [`refray::budget::ESTIMATE_SAMPLES`] samples, traced at depths 1, 2, 4, … below `max_depth`
/// and at `max_depth`, each trace within [`refray::budget::ESTIMATE_RAYS`] (and the chunk of
/// samples that crossed it). Counted, so that the check does not depend on the machine's speed.
fn assert_estimate_bounded(stderr: &str, max_depth: u32) {
    let number_before = |tail: &str| -> u64 {
        let head = &stderr[..stderr
            .find(tail)
            .unwrap_or_else(|| panic!("{tail:?}: {stderr}"))];
        head.rsplit(|c: char| !c.is_ascii_digit())
            .find(|w| !w.is_empty())
            .and_then(|w| w.parse().ok())
            .unwrap_or_else(|| panic!("no number before {tail:?}: {stderr}"))
    };
    let samples = number_before(" of its ");
    let rays = number_before(" rays traced)");
    let traces = u64::from(max_depth.next_power_of_two().trailing_zeros()) + 2;
    assert!(samples <= refray::budget::ESTIMATE_SAMPLES, "{stderr}");
    assert!(
        rays <= 2 * traces * refray::budget::ESTIMATE_RAYS,
        "{traces} traces: {stderr}"
    );
}

/// Glass inside mirrors at depth 64 asks for about 10¹² rays at 32² pixels; it ran for hours.
/// It is now refused before rendering, with the estimate and the flag that overrides, after an
/// estimate that stays within its ray budget.
#[test]
fn glass_inside_mirrors_is_refused_with_the_estimate() {
    let text = scene(64, 32, GLASS_IN_MIRRORS);
    let (run, stderr, dir) = render_within("glass-mirrors", &text, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &[
            "refusing to render: about ",
            "extrapolated to max_depth",
            "projected time",
            "more than the limit of 1.000e11 rays",
            "--max-rays N",
        ],
    );
    assert_estimate_bounded(&stderr, 64);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The estimate of a scene whose subset fits its budget is exact for that subset, and
/// `--max-rays` refuses a render whose estimate is larger.
#[test]
fn max_rays_refuses_a_render_estimated_to_exceed_it() {
    let text = scene(100, 4, MIRROR_SPHERE);
    let (run, stderr, dir) = render("max-rays", &text, &["--max-rays", "1000"]);
    // 16 samples × 101 rays = 1616.
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["about 1.616e3 rays", "more than the limit of 1.000e3 rays"],
    );
    let (run, stderr, dir) = render("max-rays-enough", &text, &["--max-rays", "1616"]);
    assert_eq!(run.status.code(), Some(0), "stderr: {stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The cap the render itself runs under: once the rays counted reach it, no specular ray is
/// cast, so even a path tree of 2⁶⁴ rays ends (the render then fails; the CLI test above shows
/// the estimate refusing first).
#[test]
fn the_ray_cap_bounds_a_path_tree_that_splits_at_every_bounce() {
    let scene = xml::load_str(
        &scene(64, 1, GLASS_IN_MIRRORS),
        Path::new("."),
        "glass.xml",
        &[],
    )
    .unwrap();
    let accel = Brute::new(&scene.primitives);
    let cap = 100_000;
    let whitted = Whitted::new(&scene, &accel, Robust).with_ray_cap(cap);
    let (ray, t_max) = scene.camera.generate_ray(0.5, 0.5);
    let mut counts = RayCounts::default();
    let _ = whitted.camera_radiance(&ray, t_max, &mut counts);
    // Past the cap, each of the at most 64 open levels casts the one ray already counted.
    assert!((cap..=cap + 2 * 64).contains(&counts.total()), "{counts:?}");
}

/// Every kind of specular lobe is bounded by the one depth and ray budget: a closed sphere of
/// each lobe-making BSDF around the camera (its normals turned inwards, so that every camera
/// ray bounces until `max_depth`), at a depth whose rays exceed `--max-rays`, is refused with
/// the estimate, as the mirror is. A blend's and a plastic's lobes once escaped both the ray
/// cap and the estimate's depth: two blended glass spheres at depth 40 ran past a minute.
#[test]
fn every_lobe_kind_is_bounded_by_the_one_budget() {
    let kinds = [
        (
            "conductor",
            r#"<bsdf type="conductor"><string name="material" value="none"/></bsdf>"#,
        ),
        ("dielectric", r#"<bsdf type="dielectric"/>"#),
        ("thindielectric", r#"<bsdf type="thindielectric"/>"#),
        ("plastic", r#"<bsdf type="plastic"/>"#),
        (
            "blend-glass",
            r#"<bsdf type="blendbsdf"><float name="weight" value="0.5"/><bsdf type="dielectric"/><bsdf type="dielectric"/></bsdf>"#,
        ),
        (
            "blend-mirror-diffuse",
            r#"<bsdf type="blendbsdf"><float name="weight" value="0.3"/><bsdf type="diffuse"/><bsdf type="conductor"><string name="material" value="none"/></bsdf></bsdf>"#,
        ),
        (
            "twosided-plastic",
            r#"<bsdf type="twosided"><bsdf type="plastic"/></bsdf>"#,
        ),
    ];
    for (name, bsdf) in kinds {
        let body = format!(
            r#"    <shape type="sphere">
        <float name="radius" value="3"/>
        <boolean name="flip_normals" value="true"/>
        {bsdf}
    </shape>"#
        );
        let text = scene(2000, 4, &body);
        let (run, stderr, dir) = render_within(name, &text, &["--max-rays", "5000"]);
        assert_refused(
            &run,
            &stderr,
            &dir,
            &[
                "refusing to render: about ",
                "more than the limit of 5.000e3 rays",
            ],
        );
        assert_estimate_bounded(&stderr, 2000);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Two blended glass spheres facing each other at depth 40 (`2⁴⁰` paths a sample): refused
/// by the estimate, within its ray budget.
#[test]
fn blended_glass_spheres_at_depth_40_are_refused() {
    let glass = r#"<bsdf type="blendbsdf"><float name="weight" value="0.5"/><bsdf type="dielectric"/><bsdf type="dielectric"/></bsdf>"#;
    let body = format!(
        r#"    <shape type="sphere"><point name="center" value="-0.6, 0.2, -2"/><float name="radius" value="0.7"/>{glass}</shape>
    <shape type="sphere"><point name="center" value="0.9, 0.4, -2.2"/><float name="radius" value="0.7"/>{glass}</shape>"#
    );
    let text = scene(40, 16, &body);
    let (run, stderr, dir) = render_within("blend-glass-40", &text, &["--max-rays", "20000"]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &[
            "refusing to render: about ",
            "more than the limit of 2.000e4 rays",
        ],
    );
    assert_estimate_bounded(&stderr, 40);
    std::fs::remove_dir_all(&dir).unwrap();
}

// 3. Sizes -----------------------------------------------------------------------------------

/// A film side whose square overflows `u32` panicked; a side past the limit is a scene error.
#[test]
fn a_film_side_past_the_limit_is_refused_at_its_line() {
    let text = scene(5, 1, MIRROR_SPHERE).replace(
        r#"<integer name="width" value="1""#,
        r#"<integer name="width" value="1048592""#,
    );
    let (run, stderr, dir) = render("film-side", &text, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &[
            "scene.xml:7:",
            "the film width 1048592 exceeds refray's limit of 65536 pixels",
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// 60000² = 3.6 G pixels silently started rendering. It is refused unless `--max-pixels`
/// allows it; a crop of such a film is as cheap as its own pixels.
#[test]
fn too_many_pixels_are_refused_unless_allowed_and_a_crop_counts_its_own() {
    let text = scene(5, 60000, MIRROR_SPHERE);
    let (run, stderr, dir) = render("pixels", &text, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &[
            "60000×60000 = 3600000000 pixels",
            "--max-pixels N",
            "--crop",
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
    let (run, stderr, dir) = render("pixels-crop", &text, &["--crop", "100,200,4,4"]);
    assert_eq!(run.status.code(), Some(0), "stderr: {stderr}");
    let (run, stderr, dir2) = render(
        "pixels-low",
        &scene(5, 8, MIRROR_SPHERE),
        &["--max-pixels", "63"],
    );
    assert_refused(
        &run,
        &stderr,
        &dir2,
        &["8×8 = 64 pixels, more than the limit of 63"],
    );
    let (run, stderr, dir3) = render("pixels-max", &text, &["--max-pixels", "4294967296"]);
    assert_refused(
        &run,
        &stderr,
        &dir3,
        &["--max-pixels 4294967296", "at most 4294967295"],
    );
    for d in [dir, dir2, dir3] {
        std::fs::remove_dir_all(&d).unwrap();
    }
}

/// `--spp 4294967295` hung behind a wrong note (its square overflowed), `--threads 100000`
/// hung starting threads, and a `sample_count` past the limit is refused at its line.
#[test]
fn samples_and_threads_past_their_limits_are_refused() {
    let text = scene(5, 4, MIRROR_SPHERE);
    let (run, stderr, dir) = render("spp", &text, &["--spp", "4294967295"]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["--spp 4294967295: refray takes at most 65536"],
    );
    let (run, stderr, dir) = render("spp-max", &text, &["--spp", "65536", "--crop", "0,0,1,1"]);
    assert_eq!(run.status.code(), Some(0), "stderr: {stderr}");
    std::fs::remove_dir_all(&dir).unwrap();
    let (run, stderr, dir) = render("threads", &text, &["--threads", "100000"]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["--threads 100000: refray runs at most 256 threads"],
    );
    let counted = text.replace(
        r#"<integer name="sample_count" value="1"/>"#,
        r#"<integer name="sample_count" value="65537"/>"#,
    );
    let (run, stderr, dir) = render("sample-count", &counted, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &[
            "scene.xml:6:",
            "sample_count 65537: refray takes at most 65536 samples per pixel",
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

// 4. Loader ----------------------------------------------------------------------------------

/// `$a$a` defaults double at every step; 40 steps would be a terabyte. Refused at the step
/// that passes 1 MiB.
#[test]
fn defaults_that_grow_exponentially_are_refused() {
    let mut text =
        String::from("<scene version=\"3.0.0\">\n<default name=\"a0\" value=\"xxxxxxxx\"/>\n");
    for i in 1..40 {
        text += &format!(
            "<default name=\"a{i}\" value=\"$a{}$a{}\"/>\n",
            i - 1,
            i - 1
        );
    }
    text += "</scene>\n";
    let (run, stderr, dir) = render("defaults", &text, &[]);
    // a17 is 2²⁰ bytes, a18 would be twice that; it is on line 20: the loader built at most
    // 2 MiB of values before it stopped.
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["scene.xml:20:1", "longer than 1048576 bytes"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One long value used in many places grows linearly per use but without bound in all; the
/// whole file's substitutions are bounded too.
#[test]
fn a_long_default_used_many_times_is_refused() {
    let long = "x".repeat(1 << 19);
    let mut text = format!("<scene version=\"3.0.0\">\n<default name=\"a\" value=\"{long}\"/>\n");
    for _ in 0..200 {
        text += "<default name=\"b\" value=\"$a\"/>\n";
    }
    text += "</scene>\n";
    let (run, stderr, dir) = render("defaults-many", &text, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["all substituted values together longer than 67108864"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Reading `/dev/zero` as a scene never ended; it is refused after the file-size limit.
#[test]
fn an_endless_file_is_refused() {
    let dir = scratch_dir("dev-zero");
    let out = dir.join("out.exr");
    let run = refray(&["render", "/dev/zero", "-q", "-o", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("/dev/zero: cannot read the scene file: it is not a regular file")
            && stderr.contains("at most 256 MiB"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The counters of [`refray::scene::LoadTally`], by name.
fn tally_counters(t: &refray::scene::LoadTally) -> [(&'static str, u64); 6] {
    [
        ("bytes", t.bytes),
        ("includes", u64::from(t.includes)),
        ("files_read", u64::from(t.files_read)),
        ("path_lookups", t.path_lookups),
        ("name_lookups", t.name_lookups),
        ("location_steps", t.location_steps),
    ]
}

/// One construct of a scene, `n` times: the scene's text (written as `scene.xml` in `dir`,
/// beside any file it needs).
type Construct = fn(&Path, usize) -> String;

/// Each construct that once made loading quadratic, at `n` and `10 n` elements: every counter
/// of the loader's work ([`refray::scene::LoadTally`]) grows at most elevenfold (quadratic work
/// would grow a hundredfold), and the counter that sees the construct grows at least fivefold
/// (it is counted at all). Counted, not timed, so that the machine's speed and load cannot
/// change the outcome. The history: each element's location was found by scanning the text
/// from its start (2k spheres 0.4 s, 20k over 20 s); each `$` and `<default>` scanned every
/// parameter defined before it; every mesh name searched every `<path>` given.
#[test]
fn loading_work_is_linear_in_the_number_of_elements() {
    const SPHERE: &str = r#"<shape type="sphere"><point name="center" x="0" y="0" z="-5"/><float name="radius" value="0.2"/><bsdf type="diffuse"/></shape>"#;
    fn spheres(n: usize, sep: &str) -> String {
        scene(5, 4, &vec![SPHERE; n].join(sep))
    }
    let constructs: [(&str, &str, usize, Construct); 7] = [
        (
            "spheres on separate lines",
            "location_steps",
            300,
            |_, n| spheres(n, "\n"),
        ),
        ("spheres on one line", "location_steps", 300, |_, n| {
            spheres(n, " ")
        }),
        ("chained <default>s", "name_lookups", 300, |_, n| {
            let mut top = String::from("<default name=\"p0\" value=\"3\"/>\n");
            for i in 1..n {
                top += &format!("<default name=\"p{i}\" value=\"$p{}\"/>\n", i - 1);
            }
            scene(5, 4, "").replacen(
                "<integrator type=\"whitted\"><integer name=\"max_depth\" value=\"5\"/>",
                &format!(
                    "{top}<integrator type=\"whitted\"><integer name=\"max_depth\" value=\"$p{}\"/>",
                    n - 1
                ),
                1,
            )
        }),
        (
            "one parameter substituted everywhere",
            "name_lookups",
            300,
            |_, n| {
                let body = vec![SPHERE.replace("\"0.2\"", "\"$r\""); n].join("\n");
                scene(
                    5,
                    4,
                    &format!("<default name=\"r\" value=\"0.2\"/>\n{body}"),
                )
            },
        ),
        ("ids and <ref>s", "name_lookups", 300, |_, n| {
            let mut body = String::new();
            for i in 0..n {
                body += &format!("<bsdf type=\"diffuse\" id=\"b{i}\"/>\n");
            }
            for i in 0..n {
                body += &SPHERE.replace("<bsdf type=\"diffuse\"/>", &format!("<ref id=\"b{i}\"/>"));
                body += "\n";
            }
            scene(5, 4, &body)
        }),
        ("one file included many times", "includes", 100, |dir, n| {
            let one = format!("<scene version=\"3.0.0\">{SPHERE}</scene>\n");
            std::fs::write(dir.join("one.xml"), one).unwrap();
            scene(5, 4, &"<include filename=\"one.xml\"/>\n".repeat(n))
        }),
        (
            "<path>s and the meshes they resolve",
            "path_lookups",
            100,
            |dir, n| {
                std::fs::create_dir_all(dir.join("d")).unwrap();
                let mut body = String::new();
                for i in 0..n {
                    let tri = format!("v {i} 0 -5\nv {i}.5 0 -5\nv {i} 1 -5\nf 1 2 3\n");
                    std::fs::write(dir.join(format!("tri{i}.obj")), tri).unwrap();
                    // A directory listed again moves to the front (it is listed once); each mesh
                    // is looked for in it, then found beside the scene.
                    body += &format!(
                        "<path value=\"d\"/><shape type=\"obj\"><string name=\"filename\" value=\"tri{i}.obj\"/></shape>\n"
                    );
                }
                scene(5, 4, &body)
            },
        ),
    ];
    for (k, (what, seen_by, n, text)) in constructs.into_iter().enumerate() {
        let counted = |n: usize| {
            let dir = scratch_dir(&format!("linear-{k}-{n}"));
            let path = dir.join("scene.xml");
            std::fs::write(&path, text(&dir, n)).unwrap();
            let s = xml::load_file(&path, &[]).unwrap_or_else(|e| panic!("{what}: {e}"));
            std::fs::remove_dir_all(&dir).unwrap();
            tally_counters(&s.loaded)
        };
        let (small, large) = (counted(n), counted(10 * n));
        for ((name, a), (_, b)) in small.into_iter().zip(large) {
            assert!(
                b <= 11 * a,
                "{what}: {name} {a} at {n} elements, {b} at {}",
                10 * n
            );
            if name == seen_by {
                assert!(
                    b >= 5 * a && a > 0,
                    "{what}: {name} {a} at {n} elements, {b} at {} (not counted?)",
                    10 * n
                );
            }
        }
    }
}

// 5. Values ----------------------------------------------------------------------------------

/// Numbers finite in f64 but not in f32 gave ∞, NaN or black images with exit code 0; each is
/// refused at its line, whatever the property.
#[test]
fn numbers_that_overflow_f32_are_refused_at_their_line() {
    let cases = [
        (
            r#"<rgb name="intensity" value="1"/>"#,
            r#"<rgb name="intensity" value="1e39"/>"#,
            "\"intensity\" = 1e39",
        ),
        (
            r#"<point name="position" value="0, 1, 0"/>"#,
            r#"<point name="position" value="0, 1e39, 0"/>"#,
            "\"position\" = 1e39",
        ),
        (
            r#"<float name="radius" value="0.5"/>"#,
            r#"<float name="radius" value="-1e39"/>"#,
            "\"radius\" = -1e39",
        ),
        (
            r#"<bsdf type="dielectric"/>"#,
            r#"<bsdf type="dielectric"><float name="int_ior" value="1e39"/></bsdf>"#,
            "\"int_ior\" = 1e39",
        ),
        (
            r#"<bsdf type="dielectric"/>"#,
            r#"<bsdf type="dielectric"><rgb name="specular_reflectance" value="0.5, 1e39, 0.5"/></bsdf>"#,
            "\"specular_reflectance\" = 1e39",
        ),
        (
            r#"<boolean name="flip_normals" value="true"/>"#,
            r#"<boolean name="flip_normals" value="true"/><transform name="to_world"><matrix value="1e39 0 0 0 0 1e39 0 0 0 0 1e39 0 0 0 0 1"/></transform>"#,
            "\"to_world\" = 1e39",
        ),
    ];
    for (k, (from, to, needle)) in cases.iter().enumerate() {
        let text = scene(5, 4, GLASS_IN_MIRRORS).replacen(from, to, 1);
        assert_ne!(
            text,
            scene(5, 4, GLASS_IN_MIRRORS),
            "case {k} changed nothing"
        );
        let (run, stderr, dir) = render(&format!("f32-{k}"), &text, &[]);
        assert_refused(
            &run,
            &stderr,
            &dir,
            &["scene.xml:", needle, "does not fit in f32"],
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
    let constant = scene(
        5,
        4,
        r#"    <emitter type="constant"><rgb name="radiance" value="1e39"/></emitter>"#,
    );
    let (run, stderr, dir) = render("f32-radiance", &constant, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["\"radiance\" = 1e39", "does not fit in f32"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two IORs that each fit f32 but whose ratio does not (1e30 / 1e-30) are refused too.
#[test]
fn an_ior_ratio_outside_f32_is_refused() {
    let text = scene(5, 4, GLASS_IN_MIRRORS).replace(
        r#"<bsdf type="dielectric"/>"#,
        r#"<bsdf type="dielectric"><float name="int_ior" value="1e30"/><float name="ext_ior" value="1e-30"/></bsdf>"#,
    );
    let (run, stderr, dir) = render("ior-ratio", &text, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["int_ior / ext_ior = 1e30 / 1e-30 = inf"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every input fits f32, but a light of 3e38 W/sr a quarter unit from a white wall gives ∞:
/// the render fails naming the first such pixel instead of writing the image.
#[test]
fn a_render_with_a_non_finite_pixel_fails_naming_it() {
    let text = r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectance" value="1"/></bsdf></shape>
    <emitter type="point"><point name="position" value="0, 0, 0.25"/><rgb name="intensity" value="3e38"/></emitter>
</scene>
"#;
    let (run, stderr, dir) = render("non-finite", text, &[]);
    assert_refused(
        &run,
        &stderr,
        &dir,
        &["pixel (3, 3) is [inf, inf, inf] (not finite)"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
