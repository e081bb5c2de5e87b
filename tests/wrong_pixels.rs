//! Wrong pixels without complaint: inputs that rendered black, white or partly black images
//! with exit code 0. Each now gives the right image, checked against an image made another
//! way (the box filter's, a constant background), or a clear refusal.

mod common;

use std::path::Path;

use common::scratch_dir;
use refray::accel::brute::Brute;
use refray::render::{Image, RenderSettings, render};
use refray::scene::Scene;
use refray::scene::xml::load_str;

/// An 8×8 film with the filter `rfilter` and `spp` samples per pixel, looking at a diffuse
/// sphere lit by a point light in front of a constant background: every pixel differs from
/// its neighbours.
fn scene_text(rfilter: &str, spp: u32, body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="{spp}"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>
            {rfilter}
        </film>
    </sensor>
{body}
</scene>
"#
    )
}

const SPHERE: &str = r#"    <shape type="sphere"><float name="radius" value="1.2"/><bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.5, 0.3"/></bsdf></shape>
    <emitter type="point"><point name="position" value="2, 2, 3"/><rgb name="intensity" value="20"/></emitter>
    <emitter type="constant"><rgb name="radiance" value="0.1, 0.2, 0.3"/></emitter>"#;

fn load(text: &str) -> Scene {
    load_str(text, Path::new("."), "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"))
}

fn render_scene(scene: &Scene) -> anyhow::Result<Image> {
    let accel = Brute::new(&scene.primitives);
    let settings = RenderSettings {
        samples_per_axis: scene.samples_per_axis,
        threads: Some(1),
        progress: false,
        window: None,
    };
    render(scene, &accel, &settings).map(|(image, _)| image)
}

fn bits(image: &Image) -> Vec<[u32; 3]> {
    image
        .pixels
        .iter()
        .map(|p| p.to_array().map(f32::to_bits))
        .collect()
}

fn filter(plugin: &str, param: &str, value: &str) -> String {
    format!(r#"<rfilter type="{plugin}"><float name="{param}" value="{value}"/></rfilter>"#)
}

// Filters ------------------------------------------------------------------------------------

/// A gaussian of stddev below 0.00197 (whose coefficients Mitsuba scales past f32, so that
/// every weight was NaN and the image black) and a tent of subnormal radius (whose `1/r` is
/// infinite) weigh only a sample at the pixel's centre: at 1 spp (and at 3×3, whose centre
/// sample is the same ray) each pixel is that sample, the box filter's 1-spp image bit for bit.
#[test]
fn filters_narrower_than_a_pixel_keep_the_centre_sample() {
    let box_image =
        render_scene(&load(&scene_text(r#"<rfilter type="box"/>"#, 1, SPHERE))).unwrap();
    let lit = box_image.pixels.iter().filter(|p| p.min_element() > 0.0);
    assert!(lit.count() >= 32, "most of the box image is not black");
    let narrow = [
        ("gaussian", "stddev", "0.05"),
        ("gaussian", "stddev", "0.002"),
        ("gaussian", "stddev", "0.00196"),
        ("gaussian", "stddev", "1e-3"),
        ("gaussian", "stddev", "1e-20"),
        ("gaussian", "stddev", "1e-40"),
        ("gaussian", "stddev", "1.5e-45"),
        ("tent", "radius", "0.01"),
        ("tent", "radius", "1e-38"),
        ("tent", "radius", "1e-40"),
        ("tent", "radius", "1.5e-45"),
    ];
    for spp in [1, 9] {
        for (plugin, param, value) in narrow {
            let image = render_scene(&load(&scene_text(
                &filter(plugin, param, value),
                spp,
                SPHERE,
            )))
            .unwrap_or_else(|e| panic!("{plugin} {value} at {spp} spp: {e}"));
            assert_eq!(
                bits(&image),
                bits(&box_image),
                "{plugin} {param} {value} at {spp} spp differs from the box image"
            );
        }
    }
}

/// With an even number of samples per axis no sample lies at a pixel's centre; a filter
/// narrower than the distance to the nearest one (1/2N) weighs none of them, and every pixel
/// was black. The render refuses it, saying why; a filter just wide enough renders.
#[test]
fn a_filter_that_weighs_no_sample_is_refused() {
    for (plugin, param, value, spp) in [
        ("tent", "radius", "0.25", 4),
        ("tent", "radius", "0.1", 4),
        ("tent", "radius", "1e-40", 16),
        ("gaussian", "stddev", "0.05", 4),
        ("gaussian", "stddev", "1e-3", 4),
        ("gaussian", "stddev", "1e-40", 64),
    ] {
        let scene = load(&scene_text(&filter(plugin, param, value), spp, SPHERE));
        let err = render_scene(&scene).expect_err("a black image must be refused");
        let msg = format!("{err:#}");
        let n = (spp as f64).sqrt() as u32;
        for needle in [
            &format!(
                "{plugin} filter ({param} {})",
                value.parse::<f32>().unwrap()
            ),
            &format!("none of the {n}×{n} samples"),
            "every pixel would be black",
        ] {
            assert!(msg.contains(needle), "{needle:?} not in: {msg}");
        }
    }
    // A tent of radius 0.3 weighs the four samples 0.25 from the centre alike: the box
    // filter's 2×2 image, but for the rounding of the weighted mean.
    let scene = load(&scene_text(&filter("tent", "radius", "0.3"), 4, SPHERE));
    let image = render_scene(&scene).unwrap();
    let box_image =
        render_scene(&load(&scene_text(r#"<rfilter type="box"/>"#, 4, SPHERE))).unwrap();
    for (p, q) in image.pixels.iter().zip(&box_image.pixels) {
        assert!(
            (*p - *q).abs().max_element() <= 1e-6 * q.max_element(),
            "{p} vs {q}"
        );
    }
}

/// Mitsuba's film divides a pixel's weighted sum by its weight sum whenever that is not 0,
/// negative too. A mitchell filter with B = 10 has a negative centre lobe: at the film's
/// edges, where the neighbours' samples are missing, the weight sums are negative, and those
/// pixels were black. Before a constant background every pixel is the background.
#[test]
fn negative_weight_sums_divide_as_mitsubas_film() {
    let rfilter = r#"<rfilter type="mitchell"><float name="B" value="10"/><float name="C" value="0"/></rfilter>"#;
    let body =
        r#"    <emitter type="constant"><rgb name="radiance" value="0.25, 0.5, 0.75"/></emitter>"#;
    let image = render_scene(&load(&scene_text(rfilter, 1, body))).unwrap();
    for (i, p) in image.pixels.iter().enumerate() {
        let want = glam::Vec3::new(0.25, 0.5, 0.75);
        assert!(
            (*p - want).abs().max_element() <= 1e-6,
            "pixel ({}, {}) is {p}, not the background {want}",
            i % 8,
            i / 8
        );
    }
}

// Spectra ------------------------------------------------------------------------------------

/// A spectrum whose values, or whose RGB before clipping, are beyond f32 gave ∞ or NaN that
/// clipping turned into white or black (1e300 white, 1e308 black). Every form of spectrum
/// (uniform value, `λ:v` list, spectrum file) and `<rgb>` in every role (reflectance, an
/// unbounded conductor index, emission) is refused at its line, naming the value.
#[test]
fn spectra_beyond_f32_are_refused_at_their_line() {
    let dir = scratch_dir("spectra");
    std::fs::write(dir.join("huge.spd"), "400 1e300\n700 1e300\n").unwrap();
    std::fs::write(dir.join("big.spd"), "360 3e38\n830 3e38\n").unwrap();
    let diffuse =
        |p: &str| format!(r#"<shape type="sphere"><bsdf type="diffuse">{p}</bsdf></shape>"#);
    let conductor = |p: &str| {
        format!(
            r#"<shape type="sphere"><bsdf type="conductor">{p}<spectrum name="k" value="1"/></bsdf></shape>"#
        )
    };
    let light = |p: &str| {
        format!(r#"<emitter type="point"><point name="position" value="0, 0, 3"/>{p}</emitter>"#)
    };
    let constant = |p: &str| format!(r#"<emitter type="constant">{p}</emitter>"#);
    let cases: Vec<(String, &str)> = vec![
        (
            diffuse(r#"<spectrum name="reflectance" value="1e308"/>"#),
            "1e308",
        ),
        (
            diffuse(r#"<spectrum name="reflectance" value="1e300"/>"#),
            "1e300",
        ),
        (
            diffuse(r#"<spectrum name="reflectance" value="400:1e308, 700:1e308"/>"#),
            "1e308",
        ),
        (
            diffuse(r#"<spectrum name="reflectance" value="400:1e300, 700:1e300"/>"#),
            "1e300",
        ),
        (
            diffuse(r#"<spectrum name="reflectance" value="400:0.5, 5e40:0.5"/>"#),
            "5e40",
        ),
        (
            diffuse(r#"<spectrum name="reflectance" filename="huge.spd"/>"#),
            "1e300",
        ),
        (
            diffuse(r#"<rgb name="reflectance" value="1e300"/>"#),
            "1e300",
        ),
        (
            conductor(r#"<spectrum name="eta" value="400:1e300, 700:1e300"/>"#),
            "1e300",
        ),
        (conductor(r#"<spectrum name="eta" value="1e39"/>"#), "1e39"),
        (
            light(r#"<spectrum name="intensity" value="1e308"/>"#),
            "1e308",
        ),
        (
            light(r#"<spectrum name="intensity" value="400:1e308, 700:1e308"/>"#),
            "1e308",
        ),
        (light(r#"<rgb name="intensity" value="1e308"/>"#), "1e308"),
        // Values that fit f32, whose RGB does not: 3e38 · 1.2048 (sRGB's red for a flat
        // emission spectrum).
        (
            light(r#"<spectrum name="intensity" value="3e38"/>"#),
            "3.61438e38",
        ),
        (
            constant(r#"<spectrum name="radiance" value="360:3e38, 830:3e38"/>"#),
            "does not fit",
        ),
        (
            constant(r#"<spectrum name="radiance" filename="big.spd"/>"#),
            "does not fit",
        ),
    ];
    for (body, value) in &cases {
        let text = scene_text(r#"<rfilter type="box"/>"#, 1, &format!("    {body}"));
        let err = match load_str(&text, &dir, "t.xml", &[]) {
            Ok(_) => panic!("loaded: {body}"),
            Err(e) => e,
        };
        let msg = err.to_string();
        assert_eq!((err.file.as_str(), err.line), ("t.xml", 11), "{msg}");
        for needle in [*value, "does not fit in f32"] {
            assert!(msg.contains(needle), "{needle:?} not in: {msg}");
        }
    }
    // Just inside: a flat reflectance of 3e38 clips to white, as in Mitsuba, and a uniform
    // emission of 1e38 stays finite.
    for body in [
        diffuse(r#"<spectrum name="reflectance" value="400:3e38, 700:3e38"/>"#),
        light(r#"<spectrum name="intensity" value="1e38"/>"#),
    ] {
        let text = scene_text(r#"<rfilter type="box"/>"#, 1, &format!("    {body}"));
        load_str(&text, &dir, "t.xml", &[]).unwrap_or_else(|e| panic!("{body}: {e}"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// --whitted ----------------------------------------------------------------------------------

/// `--whitted` stands in for the integrator whose radiance is the image: inside Mitsuba's
/// wrappers (`moment`, `aov`, `stokes`, nested in each other too) that is the innermost one,
/// and its depth is the one used. `stokes` was not unwrapped: the note said Mitsuba's −1 and
/// refray's default of 5 bounces, though the nested path tracer says 3 (1 bounce).
#[test]
fn whitted_unwraps_every_wrapper_for_the_depth() {
    use refray::scene::xml::{IntegratorPolicy, load_str_with};
    let path = |d: i64| {
        format!(r#"<integrator type="path"><integer name="max_depth" value="{d}"/></integrator>"#)
    };
    let wrap = |w: &str, inner: &str| format!(r#"<integrator type="{w}">{inner}</integrator>"#);
    let cases = [
        (wrap("stokes", &path(3)), "stokes > path", 1),
        (wrap("moment", &path(3)), "moment > path", 1),
        (
            wrap(
                "aov",
                &format!(r#"<string name="aovs" value="d:depth"/>{}"#, path(3)),
            ),
            "aov > path",
            1,
        ),
        (
            wrap("moment", &wrap("stokes", &path(4))),
            "moment > stokes > path",
            2,
        ),
        (
            wrap("stokes", &wrap("aov", &wrap("moment", &path(7)))),
            "stokes > aov > moment > path",
            5,
        ),
        (
            wrap("stokes", r#"<integrator type="direct"/>"#),
            "stokes > direct",
            0,
        ),
        (
            wrap(
                "stokes",
                r#"<integrator type="volpath"><integer name="max_depth" value="-1"/></integrator>"#,
            ),
            "stokes > volpath",
            5,
        ),
        // refray's own integrator keeps its own depth (not read as Mitsuba's path depth).
        (
            wrap(
                "moment",
                r#"<integrator type="whitted"><integer name="max_depth" value="3"/></integrator>"#,
            ),
            "moment > whitted",
            3,
        ),
    ];
    for (integrator, replaced, depth) in cases {
        let text = scene_text(r#"<rfilter type="box"/>"#, 1, SPHERE)
            .replace(r#"<integrator type="whitted"/>"#, &integrator);
        let (scene, sub) = load_str_with(
            &text,
            Path::new("."),
            "t.xml",
            &[],
            IntegratorPolicy::SubstituteWhitted,
        )
        .unwrap_or_else(|e| panic!("{integrator}: {e}"));
        let sub = sub.expect("a substitution is recorded");
        assert_eq!(
            (sub.replaced.as_str(), sub.max_depth, scene.max_depth),
            (replaced, depth, depth),
            "{integrator}: {sub}"
        );
    }
    // A wrapper with nothing inside has no radiance to stand in for.
    for w in ["stokes", "moment", "aov"] {
        let text = scene_text(r#"<rfilter type="box"/>"#, 1, SPHERE)
            .replace(r#"<integrator type="whitted"/>"#, &wrap(w, ""));
        let e = match load_str_with(
            &text,
            Path::new("."),
            "t.xml",
            &[],
            IntegratorPolicy::SubstituteWhitted,
        ) {
            Ok(_) => panic!("{w} without a nested integrator loaded"),
            Err(e) => e,
        };
        assert!(e.message.contains("without a nested <integrator>"), "{e}");
    }
}

// merge --------------------------------------------------------------------------------------

fn refray_in(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_refray"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run refray")
}

#[track_caller]
fn ok(run: &std::process::Output) {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

fn sha256(path: &Path) -> String {
    use sha2::Digest;
    let digest = sha2::Sha256::digest(std::fs::read(path).unwrap());
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The merge scene: its filter in an included file, its depth a `<default>`.
fn merge_scene(dir: &Path, colour: &str) {
    let text = scene_text(
        r#"<include filename="filter.xml"/>"#,
        4,
        &SPHERE.replace("0.8, 0.5, 0.3", colour),
    )
    .replace(
        r#"<integrator type="whitted"/>"#,
        r#"<default name="depth" value="3"/><integrator type="whitted"><integer name="max_depth" value="$depth"/></integrator>"#,
    );
    std::fs::write(dir.join("scene.xml"), text).unwrap();
}

/// Renders the tile `name` (the top or bottom half of the 8×8 image) with `extra` arguments.
fn tile(dir: &Path, name: &str, top: bool, extra: &[&str]) {
    let crop = if top { "0,0,8,4" } else { "0,4,8,4" };
    let mut args = vec!["render", "scene.xml", "-q", "--crop", crop, "-o", name];
    args.extend_from_slice(extra);
    ok(&refray_in(dir, &args));
}

/// Asserts that `merge t0.exr t1.exr -o m.exr` fails naming each of `needles`, and writes
/// nothing.
#[track_caller]
fn merge_refused(dir: &Path, tiles: &[&str], needles: &[&str]) {
    let mut args = vec!["merge"];
    args.extend_from_slice(tiles);
    args.extend_from_slice(&["-o", "m.exr"]);
    let run = refray_in(dir, &args);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{tiles:?} merged: {stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    }
    for f in ["m.exr", "m.png", "m.json"] {
        assert!(!dir.join(f).exists(), "a refused merge wrote {f}");
    }
}

/// `merge` read neither sidecars nor pixel values: tiles of different scenes, spp, filters,
/// `-D` values, versions merged silently, as did NaN and ∞ tiles, and a merge over an earlier
/// render's set left that render's sidecar beside the new image. Now the tiles' sidecars must
/// agree on all but the crop (the scene and the files it was read from by content, not by
/// path), every pixel must be finite, and the merge writes its own sidecar in the same set.
#[test]
fn merge_checks_the_tiles_are_one_render_and_writes_one_set() {
    let dir = scratch_dir("merge");
    merge_scene(&dir, "0.8, 0.5, 0.3");
    std::fs::write(
        dir.join("filter.xml"),
        r#"<rfilter version="3.0.0" type="tent"/>"#,
    )
    .unwrap();
    ok(&refray_in(
        &dir,
        &["render", "scene.xml", "-q", "-o", "full.exr"],
    ));
    tile(&dir, "t0.exr", true, &[]);
    tile(&dir, "t1.exr", false, &["--threads", "1"]);

    // Each tile against a bottom half that differs in one way.
    let variants: [(&str, &[&str], &str); 4] = [
        ("spp.exr", &["--spp", "9"], "samples_per_axis"),
        ("depth.exr", &["-D", "depth=2"], "defines"),
        ("brute.exr", &["--accel", "brute"], "accel"),
        ("offset.exr", &["--offset", "fixed"], "methods"),
    ];
    for (name, extra, field) in variants {
        tile(&dir, name, false, extra);
        merge_refused(
            &dir,
            &["t0.exr", name],
            &["are not tiles of one render", field],
        );
    }
    // The filter, changed in the included file between the tiles.
    std::fs::write(
        dir.join("filter.xml"),
        r#"<rfilter version="3.0.0" type="gaussian"/>"#,
    )
    .unwrap();
    tile(&dir, "filter.exr", false, &[]);
    merge_refused(
        &dir,
        &["t0.exr", "filter.exr"],
        &["settings.filter", "tent filter"],
    );
    std::fs::write(
        dir.join("filter.xml"),
        r#"<rfilter version="3.0.0" type="tent"/>"#,
    )
    .unwrap();
    // The scene file itself edited between the tiles.
    merge_scene(&dir, "0.2, 0.5, 0.3");
    tile(&dir, "edited.exr", false, &[]);
    merge_refused(&dir, &["t0.exr", "edited.exr"], &["scene_sha256"]);
    merge_scene(&dir, "0.8, 0.5, 0.3");
    // An included file edited in a way the settings do not show: its content is compared.
    std::fs::write(
        dir.join("filter.xml"),
        r#"<rfilter version="3.0.0" type="tent"/><!-- edited -->"#,
    )
    .unwrap();
    tile(&dir, "include.exr", false, &[]);
    merge_refused(
        &dir,
        &["t0.exr", "include.exr"],
        &["their inputs differ", "filter.xml with SHA-256"],
    );
    std::fs::write(
        dir.join("filter.xml"),
        r#"<rfilter version="3.0.0" type="tent"/>"#,
    )
    .unwrap();
    // The same files named by other paths (another working directory and relative path, a
    // copy of the scene under another name) are the same render: paths are not compared.
    std::fs::create_dir(dir.join("sub")).unwrap();
    ok(&refray_in(
        &dir.join("sub"),
        &[
            "render",
            "../scene.xml",
            "-q",
            "--crop",
            "0,4,8,4",
            "-o",
            "../elsewhere.exr",
        ],
    ));
    assert_eq!(json(&dir.join("elsewhere.json"))["scene"], "../scene.xml");
    std::fs::copy(dir.join("scene.xml"), dir.join("other.xml")).unwrap();
    ok(&refray_in(
        &dir,
        &[
            "render",
            "other.xml",
            "-q",
            "--crop",
            "0,4,8,4",
            "-o",
            "other.exr",
        ],
    ));
    for (bottom, merged) in [
        ("elsewhere.exr", "m-elsewhere.exr"),
        ("other.exr", "m-other.exr"),
    ] {
        ok(&refray_in(&dir, &["merge", "t0.exr", bottom, "-o", merged]));
        assert_eq!(
            bits(&refray::output::read_exr(&dir.join(merged)).unwrap()),
            bits(&refray::output::read_exr(&dir.join("full.exr")).unwrap()),
            "{bottom}"
        );
    }

    // Another refray version's tile.
    std::fs::copy(dir.join("t1.exr"), dir.join("old.exr")).unwrap();
    let mut side = json(&dir.join("t1.json"));
    side["refray_version"] = "0.0.1".into();
    std::fs::write(dir.join("old.json"), side.to_string()).unwrap();
    merge_refused(&dir, &["t0.exr", "old.exr"], &["refray_version", "0.0.1"]);
    // A tile without its sidecar, and one beside another tile's sidecar.
    std::fs::copy(dir.join("t1.exr"), dir.join("bare.exr")).unwrap();
    merge_refused(&dir, &["t0.exr", "bare.exr"], &["no sidecar bare.json"]);
    std::fs::copy(dir.join("spp.json"), dir.join("bare.json")).unwrap();
    merge_refused(&dir, &["t0.exr", "bare.exr"], &["bare.exr: its SHA-256 is"]);
    // A sidecar whose crop is not the EXR's.
    let mut side = json(&dir.join("t1.json"));
    side["settings"]["crop"]["y"] = 3.into();
    std::fs::write(dir.join("bare.json"), side.to_string()).unwrap();
    merge_refused(
        &dir,
        &["t0.exr", "bare.exr"],
        &["its sidecar bare.json says 0,3,8,4"],
    );

    // NaN and ∞ pixels, in tiles whose sidecars are otherwise consistent.
    let (image, window, full) = refray::output::read_exr_window(&dir.join("t1.exr")).unwrap();
    for (k, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]
        .into_iter()
        .enumerate()
    {
        let mut image = image.clone();
        image.pixels[8 + 5].y = bad; // pixel (5, 1) of the tile, (5, 5) of the image
        let name = format!("bad{k}.exr");
        refray::output::write_exr_window(&dir.join(&name), &image, window, full).unwrap();
        let mut side = json(&dir.join("t1.json"));
        side["exr_sha256"] = sha256(&dir.join(&name)).into();
        std::fs::write(dir.join(format!("bad{k}.json")), side.to_string()).unwrap();
        merge_refused(
            &dir,
            &["t0.exr", &name],
            &[
                &format!("{name}: pixel (5, 5) of the full image"),
                "not finite",
            ],
        );
    }

    // A merge over an earlier render's set replaces all three files.
    ok(&refray_in(
        &dir,
        &["render", "scene.xml", "-q", "--spp", "1", "-o", "m.exr"],
    ));
    ok(&refray_in(
        &dir,
        &["merge", "t0.exr", "t1.exr", "-o", "m.exr"],
    ));
    let merged = refray::output::read_exr(&dir.join("m.exr")).unwrap();
    let whole = refray::output::read_exr(&dir.join("full.exr")).unwrap();
    assert_eq!(
        bits(&merged),
        bits(&whole),
        "the merged tiles are the full render"
    );
    let side = json(&dir.join("m.json"));
    let full_side = json(&dir.join("full.json"));
    assert_eq!(
        side["exr_sha256"].as_str().unwrap(),
        sha256(&dir.join("m.exr"))
    );
    assert_eq!(
        side["png_sha256"].as_str().unwrap(),
        sha256(&dir.join("m.png"))
    );
    assert_eq!(side["merged_from"], serde_json::json!(["t0.exr", "t1.exr"]));
    assert_eq!(side["settings"]["crop"], serde_json::Value::Null);
    for field in ["scene", "scene_sha256", "refray_version"] {
        assert_eq!(side[field], full_side[field], "{field}");
    }
    for field in [
        "samples_per_axis",
        "max_depth",
        "filter",
        "defines",
        "width",
        "height",
    ] {
        assert_eq!(
            side["settings"][field], full_side["settings"][field],
            "{field}"
        );
    }
    let camera = |s: &serde_json::Value| s["stats"]["rays"]["camera"].as_u64().unwrap();
    let tiles = camera(&json(&dir.join("t0.json"))) + camera(&json(&dir.join("t1.json")));
    assert_eq!(camera(&side), tiles, "the tiles' rays add up");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The loader's notes name files by path (here a PLY's quad split into two triangles): tiles
/// rendered from two working directories, which name the mesh by two paths, still merge, and
/// into the full image; tiles whose notes differ in what they say do not.
#[test]
fn merge_compares_notes_without_the_paths_they_name() {
    let dir = scratch_dir("merge-notes");
    let ply = |vertices: &str| {
        format!(
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
             property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
             end_header\n{vertices}4 0 1 2 3\n"
        )
    };
    std::fs::create_dir(dir.join("meshes")).unwrap();
    std::fs::write(
        dir.join("meshes/quad.ply"),
        ply("-1 -1 0\n1 -1 0\n1 1 0\n-1 1 0\n"),
    )
    .unwrap();
    let body = r#"    <shape type="ply"><string name="filename" value="meshes/quad.ply"/><bsdf type="diffuse"/></shape>
    <emitter type="point"><point name="position" value="0, 0, 3"/><rgb name="intensity" value="20"/></emitter>"#;
    std::fs::write(
        dir.join("scene.xml"),
        scene_text(r#"<rfilter type="tent"/>"#, 4, body),
    )
    .unwrap();
    ok(&refray_in(
        &dir,
        &["render", "scene.xml", "-q", "-o", "full.exr"],
    ));
    let notes = json(&dir.join("full.json"))["notes"].to_string();
    assert!(
        notes.contains("quad.ply"),
        "no note names the mesh: {notes}"
    );
    tile(&dir, "t0.exr", true, &[]);
    std::fs::create_dir(dir.join("sub")).unwrap();
    ok(&refray_in(
        &dir.join("sub"),
        &[
            "render",
            "../scene.xml",
            "-q",
            "--crop",
            "0,4,8,4",
            "-o",
            "../t1.exr",
        ],
    ));
    let bottom_notes = json(&dir.join("t1.json"))["notes"].to_string();
    assert_ne!(notes, bottom_notes, "the two tiles name the mesh alike");
    ok(&refray_in(
        &dir,
        &["merge", "t0.exr", "t1.exr", "-o", "whole.exr"],
    ));
    assert_eq!(
        bits(&refray::output::read_exr(&dir.join("whole.exr")).unwrap()),
        bits(&refray::output::read_exr(&dir.join("full.exr")).unwrap()),
    );
    // A tile whose note says something else about the same file is not one of this render.
    let mut side = json(&dir.join("t1.json"));
    let edited = side["notes"][0]
        .as_str()
        .unwrap()
        .replace("quad.ply", "quad.ply (edited)");
    side["notes"][0] = edited.into();
    std::fs::copy(dir.join("t1.exr"), dir.join("t2.exr")).unwrap();
    std::fs::write(dir.join("t2.json"), side.to_string()).unwrap();
    merge_refused(&dir, &["t0.exr", "t2.exr"], &["notes"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
