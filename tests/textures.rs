//! Textures, uv and the smooth BSDFs added for Mitsuba's real scenes: what the loader makes of
//! them, the refusals Mitsuba shares, and values checked against Mitsuba 3.9.1 itself (numbers
//! from its `scalar_rgb` variant: `bsdf.eval`, `bsdf.sample`, `texture.eval`).

use std::path::Path;

use glam::{Vec2, Vec3};
use refray::bsdf::{Bsdf, Scatter, diffuse_parts_eval};
use refray::fresnel::Exact;
use refray::scene::Scene;
use refray::scene::xml::{SceneErrorKind, load_str};
use refray::texture::{Texture, read_image, srgb_to_linear};

fn scene(body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <film type="hdrfilm"><rfilter type="box"/></film>
    </sensor>
    {body}
</scene>"#
    )
}

fn scenes_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

fn load(body: &str) -> Result<Scene, refray::scene::xml::SceneError> {
    load_str(&scene(body), &scenes_dir(), "test.xml", &[])
}

fn close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol * b.abs().max(1e-3)
}

const WO: Vec3 = Vec3::new(0.6, 0.0, 0.8);

#[test]
fn plastic_matches_mitsuba_eval_and_specular_weight() {
    let s =
        load(r#"<bsdf type="plastic" id="p"/><shape type="sphere"><ref id="p"/></shape>"#).unwrap();
    let Scatter::Mixed { diffuse, lobes } = s.bsdf(0).scatter(WO, Vec3::Z, Vec2::ZERO, &Exact)
    else {
        panic!("plastic must have a diffuse part and a lobe")
    };
    // Mitsuba: eval(wi = (0.6, 0, 0.8), wo = +Z) = 0.161219; sample's weight·pdf = 0.0425139.
    let f = diffuse_parts_eval(&diffuse, Vec3::Z, &Exact);
    assert!(close(f.x, 0.161_219, 2e-5), "{f}");
    let lobe = lobes[0].unwrap();
    assert!(close(lobe.weight.x, 0.042_513_9, 2e-5), "{}", lobe.weight);
    assert_eq!(lobe.wi, Vec3::new(-0.6, 0.0, 0.8));
    assert!(lobes[1..].iter().all(Option::is_none));
    // One-sided: black from behind.
    assert_eq!(
        s.bsdf(0).scatter(-WO, Vec3::Z, Vec2::ZERO, &Exact),
        Scatter::Black
    );
}

#[test]
fn thindielectric_matches_mitsuba_lobes() {
    let s = load(r#"<shape type="rectangle"><bsdf type="thindielectric"/></shape>"#).unwrap();
    let Scatter::Specular {
        lobes: [Some(r), Some(t)],
    } = s.bsdf(0).scatter(WO, Vec3::Z, Vec2::ZERO, &Exact)
    else {
        panic!()
    };
    // Mitsuba: R' = 0.0851203 (mirror direction), T' = 0.91488 straight through.
    assert!(close(r.weight.x, 0.085_120_3, 2e-5), "{}", r.weight);
    assert!(close(t.weight.x, 0.914_88, 2e-5), "{}", t.weight);
    assert_eq!(t.wi, -WO);
    // The same from the other side.
    let Scatter::Specular {
        lobes: [Some(r2), _],
    } = s.bsdf(0).scatter(-WO, Vec3::Z, Vec2::ZERO, &Exact)
    else {
        panic!()
    };
    assert_eq!(r2.weight, r.weight);
}

#[test]
fn blend_weight_zero_is_the_first_child_and_mixes_like_mitsuba() {
    let s = load(
        r#"<shape type="sphere"><bsdf type="blendbsdf"><float name="weight" value="0.3"/>
            <bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf></shape>"#,
    )
    .unwrap();
    let Scatter::Mixed { diffuse, lobes } = s.bsdf(0).scatter(WO, Vec3::Z, Vec2::ZERO, &Exact)
    else {
        panic!("{:?}", s.bsdf(0))
    };
    // Mitsuba: eval = 0.111408 = 0.7 · 0.5/π.
    let f = diffuse_parts_eval(&diffuse, Vec3::Z, &Exact);
    assert!(close(f.x, 0.111_408, 2e-5), "{f}");
    assert_eq!(lobes.iter().flatten().count(), 2);
    let zero = load(
        r#"<shape type="sphere"><bsdf type="blendbsdf"><float name="weight" value="-2"/>
            <bsdf type="diffuse"/><bsdf type="dielectric"/></bsdf></shape>"#,
    )
    .unwrap();
    assert!(matches!(
        zero.bsdf(0).scatter(WO, Vec3::Z, Vec2::ZERO, &Exact),
        Scatter::Diffuse { .. }
    ));
}

#[test]
fn blend_without_weight_is_refused_like_mitsuba() {
    let e = load(
        r#"<shape type="sphere"><bsdf type="blendbsdf">
            <bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf></shape>"#,
    )
    .unwrap_err();
    assert_eq!(e.kind, SceneErrorKind::Missing);
    assert!(e.message.contains("weight"), "{e}");
    assert_eq!(e.line, 6);
}

#[test]
fn rgb_reflectance_above_one_is_refused_like_mitsuba() {
    let e = load(
        r#"<shape type="sphere"><bsdf type="diffuse">
            <rgb name="reflectance" value="1.2, 0.5, 0.5"/></bsdf></shape>"#,
    )
    .unwrap_err();
    assert_eq!(e.kind, SceneErrorKind::InvalidValue);
    assert!(e.message.contains("[0, 1]"), "{e}");
    assert_eq!(e.line, 7);
}

#[test]
fn textures_nest_or_are_referenced_and_only_textured_shapes_need_uv() {
    let s = load(
        r#"<texture type="checkerboard" id="c"><float name="color0" value="0.9"/></texture>
        <shape type="sphere"><bsdf type="diffuse"><ref name="reflectance" id="c"/></bsdf></shape>
        <shape type="sphere"><bsdf type="plastic">
            <texture type="bitmap" name="diffuse_reflectance">
                <string name="filename" value="textures/tiles.png"/></texture></bsdf></shape>
        <shape type="sphere"><bsdf type="diffuse"/></shape>"#,
    )
    .unwrap();
    let Bsdf::Diffuse {
        reflectance: Texture::Checkerboard(c),
    } = s.bsdf(0)
    else {
        panic!("{:?}", s.bsdf(0))
    };
    assert_eq!((c.color0, c.color1), (Vec3::splat(0.9), Vec3::splat(0.2)));
    assert!(s.bsdf(0).uses_uv() && s.bsdf(1).uses_uv() && !s.bsdf(2).uses_uv());
}

#[test]
fn unknown_textures_are_refused_with_the_supported_set() {
    for t in ["volume_grid", "mesh_attributes"] {
        let e = load(&format!(
            r#"<shape type="sphere"><bsdf type="diffuse">
                <texture type="{t}" name="reflectance"/></bsdf></shape>"#
        ))
        .unwrap_err();
        assert_eq!(e.kind, SceneErrorKind::Unsupported, "{e}");
        assert!(
            e.message.contains("bitmap, checkerboard, mesh_attribute"),
            "{e}"
        );
        assert_eq!(e.line, 7);
    }
}

#[test]
fn png_rows_start_at_the_top_and_8_bit_texels_are_srgb_decoded() {
    // tiles.png (validation/make_textures.py): texel (0, 0) white, (0, 5) = (200, 30, 30).
    let img = read_image(&scenes_dir().join("textures/tiles.png"), false).unwrap();
    assert_eq!((img.width, img.height, img.channels), (8, 6, 3));
    assert_eq!(&img.data[0..3], &[1.0, 1.0, 1.0]);
    let last_row = (5 * 8) * 3;
    let want = srgb_to_linear(200.0 / 255.0) as f32;
    assert_eq!(img.data[last_row], want);
    let raw = read_image(&scenes_dir().join("textures/tiles.png"), true).unwrap();
    assert_eq!(raw.data[last_row], (200.0f64 / 255.0) as f32);
}

#[test]
fn oversized_images_are_refused_from_the_header() {
    // A PNG whose header claims 40000 × 1 texels: refused before any decoding.
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        let mut crc = flate2::Crc::new();
        crc.update(&body);
        png.extend_from_slice(&(data.len() as u32).to_be_bytes());
        png.extend_from_slice(&body);
        png.extend_from_slice(&crc.sum().to_be_bytes());
    };
    let mut ihdr = 40_000u32.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&1u32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &[]);
    chunk(b"IEND", &[]);
    let dir = std::env::temp_dir().join(format!("refray-tex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("huge.png");
    std::fs::write(&path, &png).unwrap();
    let e = read_image(&path, false).unwrap_err();
    assert!(e.contains("40000×1") && e.contains("at most"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sphere_and_rectangle_uv_follow_mitsuba() {
    // A sphere rotated 90° about z: world +X is object −Y, so u = 0.75, v = 0.5 (Mitsuba).
    let s = load(
        r#"<shape type="sphere"><transform name="to_world"><rotate z="1" angle="90"/></transform>
            <bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf></shape>
        <shape type="rectangle"><bsdf type="diffuse"/></shape>"#,
    )
    .unwrap();
    let uv = s.shapes[0].uv.eval(0, 0.0, 0.0, Vec3::X, Vec3::ZERO);
    assert!(
        (uv - Vec2::new(0.75, 0.5)).abs().max_element() < 1e-6,
        "{uv}"
    );
    // The rectangle's corner 3 = (1, 1) has uv (1, 1); its barycentrics in the second face
    // (1, 3, 2) pick that corner with b1 = 1.
    let uv = s.shapes[1].uv.eval(1, 1.0, 0.0, Vec3::ZERO, Vec3::ZERO);
    assert_eq!(uv, Vec2::ONE);
}

/// `mesh_attribute` names the attribute of the shape it shades; everything Mitsuba's LLVM
/// variant would silently evaluate to 0 is refused, with the shape's line.
#[test]
fn mesh_attribute_refusals_name_the_problem() {
    let ply = |bsdf: &str| {
        format!(
            r#"<shape type="ply"><string name="filename" value="meshes/attributes.ply"/>
               {bsdf}</shape>"#
        )
    };
    let attr = |param: &str, name: &str| {
        format!(
            r#"<texture type="mesh_attribute" name="{param}"><string name="name" value="{name}"/></texture>"#
        )
    };
    let cases = [
        (
            ply(&format!(
                r#"<bsdf type="diffuse">{}</bsdf>"#,
                attr("reflectance", "vertex_missing")
            )),
            "does not carry",
        ),
        (
            format!(
                r#"<shape type="sphere"><bsdf type="diffuse">{}</bsdf></shape>"#,
                attr("reflectance", "vertex_color")
            ),
            "carries none",
        ),
        (
            ply(&format!(
                r#"<bsdf type="blendbsdf">{}<bsdf type="diffuse"/><bsdf type="conductor"/></bsdf>"#,
                attr("weight", "vertex_color")
            )),
            "as a scalar",
        ),
        (
            ply(&format!(
                r#"<bsdf type="diffuse">{}</bsdf>"#,
                attr("reflectance", "color")
            )),
            "vertex_ or face_",
        ),
    ];
    for (body, want) in cases {
        let err = load(&body).err().unwrap_or_else(|| panic!("{body} loaded"));
        let text = err.to_string();
        assert!(text.contains(want), "{body}: {text}");
        assert!(text.contains("test.xml:"), "{text}");
    }
    // The attributes the sheet does carry load, as a colour and as a blend weight.
    let s = load(&ply(&format!(
        r#"<bsdf type="blendbsdf">{}<bsdf type="diffuse">{}</bsdf><bsdf type="conductor"/></bsdf>"#,
        attr("weight", "face_gloss"),
        attr("reflectance", "vertex_color")
    )))
    .unwrap();
    assert!(s.bsdf(0).uses_uv());
    let names: Vec<&str> = s.shapes[0]
        .attributes
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    // Only the attributes its BSDF reads are copied to the shape's triangles (the sheet also
    // has vertex_w and face_shade_color, which a refusal names).
    assert_eq!(names, ["vertex_color", "face_gloss"]);
    let err = load(&ply(&format!(
        r#"<bsdf type="diffuse">{}</bsdf>"#,
        attr("reflectance", "vertex_missing")
    )))
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("it carries vertex_color, vertex_w, face_shade_color, face_gloss"),
        "{err}"
    );
}

/// `<spectrum filename>` reads a `.spd` file (comments, blank lines, a comment after a pair)
/// and converts it by role, as Mitsuba's RGB variants do: reflectance and conductor IORs
/// D65-weighted, emission not. The values are Mitsuba 3.9.1's (`llvm_ad_rgb`,
/// `mi.traverse` of the loaded scene) for `scenes/spectra/*.spd`.
#[test]
fn spectrum_files_convert_by_role_as_mitsuba() {
    let s = load(
        r#"<emitter type="point"><spectrum name="intensity" filename="spectra/lamp.spd"/></emitter>
           <shape type="sphere"><bsdf type="diffuse">
               <spectrum name="reflectance" filename="spectra/ball.spd"/></bsdf></shape>
           <shape type="sphere"><bsdf type="conductor">
               <spectrum name="eta" filename="spectra/ball.spd"/>
               <spectrum name="k" filename="spectra/lamp.spd"/></bsdf></shape>"#,
    )
    .unwrap();
    let near = |a: Vec3, b: Vec3| (a - b).abs().max_element() <= 2e-5 * b.abs().max_element();
    let refray::light::Light::Point(lamp) = &s.lights[0] else {
        panic!("not a point light")
    };
    assert!(
        near(lamp.intensity, Vec3::new(30.9139, 18.9057, 9.72404)),
        "{}",
        lamp.intensity
    );
    let Bsdf::Diffuse { reflectance } = s.bsdf(0) else {
        panic!("not diffuse")
    };
    let rho = reflectance.constant().unwrap();
    assert!(near(rho, Vec3::new(0.520738, 0.648264, 0.128881)), "{rho}");
    let Bsdf::Conductor {
        eta_k: Some((eta, k)),
        ..
    } = s.bsdf(1)
    else {
        panic!("not a conductor with eta and k")
    };
    assert!(near(*eta, Vec3::new(0.520738, 0.648264, 0.128881)), "{eta}");
    assert!(near(*k, Vec3::new(26.1529, 19.8394, 10.966)), "{k}");
}

/// A BMP (one of Mitsuba's 8-bit sRGB formats) reads as a PNG does: rows from the top (BMP
/// stores them bottom-up), texels sRGB-decoded.
#[test]
fn bmp_rows_start_at_the_top_and_are_srgb_decoded() {
    // 2 × 2, 24-bit, bottom-up: the file's first row is the image's bottom row.
    let mut bmp = b"BM".to_vec();
    let pixels: [[u8; 3]; 4] = [[0, 0, 255], [0, 255, 0], [255, 0, 0], [128, 128, 128]];
    let row_bytes = 8; // 2 × 3 bytes padded to 4
    let size = 54 + 2 * row_bytes;
    bmp.extend_from_slice(&(size as u32).to_le_bytes());
    bmp.extend_from_slice(&[0; 4]);
    bmp.extend_from_slice(&54u32.to_le_bytes());
    bmp.extend_from_slice(&40u32.to_le_bytes());
    bmp.extend_from_slice(&2i32.to_le_bytes());
    bmp.extend_from_slice(&2i32.to_le_bytes());
    bmp.extend_from_slice(&1u16.to_le_bytes());
    bmp.extend_from_slice(&24u16.to_le_bytes());
    bmp.extend_from_slice(&[0; 4]); // no compression
    bmp.extend_from_slice(&((2 * row_bytes) as u32).to_le_bytes());
    bmp.extend_from_slice(&[0; 16]);
    // Rows bottom-up, each texel as B, G, R: the bottom row is red, green; the top row blue,
    // grey 128.
    for row in [&pixels[0..2], &pixels[2..4]] {
        for p in row {
            bmp.extend_from_slice(p);
        }
        bmp.extend_from_slice(&[0, 0]);
    }
    let dir = std::env::temp_dir().join(format!("refray-bmp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.bmp");
    std::fs::write(&path, &bmp).unwrap();
    let img = read_image(&path, false).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!((img.width, img.height, img.channels), (2, 2, 3));
    let grey = srgb_to_linear(128.0 / 255.0) as f32;
    // Top row first: the file's last row.
    assert_eq!(&img.data[0..6], &[0.0, 0.0, 1.0, grey, grey, grey]);
    assert_eq!(&img.data[6..12], &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
}

/// Writes an OpenEXR file of f32 `channels` (named as given), texel (x, y) of channel c being
/// `value(x, y, c)`.
fn write_exr(
    path: &Path,
    (w, h): (usize, usize),
    channels: &[&str],
    value: impl Fn(usize, usize, usize) -> f32,
) {
    use exr::prelude::*;
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> = channels
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let samples = (0..w * h).map(|i| value(i % w, i / w, c)).collect();
            AnyChannel::new(*name, FlatSamples::F32(samples))
        })
        .collect();
    Image::from_channels((w, h), AnyChannels::sort(list))
        .write()
        .to_file(path)
        .unwrap();
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("refray-tex-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Loads `body` (with `FILE` replaced by `file`) from the scratch folder `dir`.
fn load_in(dir: &Path, body: &str, file: &Path) -> Result<Scene, refray::scene::xml::SceneError> {
    let body = body.replace("FILE", &file.display().to_string());
    load_str(&scene(&body), dir, "test.xml", &[])
}

const BITMAP: &str = r#"<shape type="sphere"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"><string name="filename" value="FILE"/><string name="filter_type" value="nearest"/></texture></bsdf></shape>"#;
const ENVMAP: &str = r#"<emitter type="envmap"><string name="filename" value="FILE"/></emitter>"#;

fn bitmap_of(s: &Scene) -> Texture {
    let mut textures = Vec::new();
    s.bsdf(0).textures(&mut textures);
    textures[0].0.clone()
}

fn envmap_texels(s: &Scene) -> Vec<Vec3> {
    let refray::light::Background::EnvMap(env) = &s.background else {
        panic!("no envmap")
    };
    env.texels.clone()
}

/// A luminance-only OpenEXR file (a `Y` channel, or `Y` and `A`) was refused ("no RGB
/// layer"); Mitsuba reads it as its `Y` format and replicates Y into R, G and B. As a bitmap
/// and as an environment map it is now the grey of its Y channel: the same values as an RGB
/// file with R = G = B = Y.
#[test]
fn a_luminance_exr_is_grey_as_in_mitsuba() {
    let dir = scratch("luminance");
    let y = |x: usize, yy: usize| 0.05 + x as f32 * 0.1 + yy as f32 * 0.01;
    let (w, h) = (4, 3);
    write_exr(&dir.join("y.exr"), (w, h), &["Y"], |x, yy, _| y(x, yy));
    write_exr(&dir.join("ya.exr"), (w, h), &["Y", "A"], |x, yy, c| {
        if c == 0 { y(x, yy) } else { 0.5 }
    });
    write_exr(
        &dir.join("rgb.exr"),
        (w, h),
        &["R", "G", "B"],
        |x, yy, _| y(x, yy),
    );
    let img = read_image(&dir.join("y.exr"), false).unwrap();
    assert_eq!((img.width, img.height, img.channels), (4, 3, 1));
    assert_eq!(img.data[2 * w + 3], y(3, 2));
    let rgb = load_in(&dir, BITMAP, &dir.join("rgb.exr")).unwrap();
    for file in ["y.exr", "ya.exr"] {
        let grey = load_in(&dir, BITMAP, &dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        for (u, v) in [(0.1, 0.1), (0.6, 0.5), (0.9, 0.95)] {
            let at = Vec2::new(u, v);
            let (g, c) = (bitmap_of(&grey).eval(at), bitmap_of(&rgb).eval(at));
            assert_eq!(g, c, "{file} at {at}");
            assert_eq!(g, Vec3::splat(g.x));
        }
        let grey = load_in(&dir, ENVMAP, &dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let rgb = load_in(&dir, ENVMAP, &dir.join("rgb.exr")).unwrap();
        assert_eq!(
            envmap_texels(&grey),
            envmap_texels(&rgb),
            "{file} as an envmap"
        );
    }
    // Luminance with other channels is not one of Mitsuba's formats: refused, saying so.
    write_exr(&dir.join("yz.exr"), (w, h), &["Y", "Z"], |_, _, _| 0.5);
    let e = load_in(&dir, BITMAP, &dir.join("yz.exr")).unwrap_err();
    assert!(
        e.message.contains("cannot read an RGB layer (or a Y layer"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A NaN or infinite texel in a bitmap was not checked at load (an envmap's was, without
/// naming it): the render failed later with a generic non-finite-pixel error. Both are now
/// refused at load with the file, the texel and the channel, by one check.
#[test]
fn non_finite_texels_are_refused_at_load_naming_the_texel() {
    let dir = scratch("non-finite");
    let (w, h) = (4, 3);
    for (k, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]
        .into_iter()
        .enumerate()
    {
        let rgb = dir.join(format!("rgb{k}.exr"));
        write_exr(&rgb, (w, h), &["R", "G", "B"], |x, y, c| {
            if (x, y, c) == (2, 1, 1) { bad } else { 0.5 }
        });
        let grey = dir.join(format!("y{k}.exr"));
        write_exr(&grey, (w, h), &["Y"], |x, y, _| {
            if (x, y) == (3, 2) { bad } else { 0.5 }
        });
        for (file, texel) in [(&rgb, "texel (2, 1)"), (&grey, "texel (3, 2)")] {
            let channel = if file == &rgb {
                "G channel"
            } else {
                "Y channel"
            };
            for body in [BITMAP, ENVMAP] {
                let e = match load_in(&dir, body, file) {
                    Ok(_) => panic!("{} with {bad} loaded", file.display()),
                    Err(e) => e,
                };
                let msg = e.to_string();
                assert_eq!((e.file.as_str(), e.line), ("test.xml", 6), "{msg}");
                for needle in [
                    &file.display().to_string(),
                    texel,
                    channel,
                    &bad.to_string(),
                ] {
                    assert!(msg.contains(needle), "{needle:?} not in: {msg}");
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The texels of the bitmap `file` (under scenes/) stored as `format` says.
fn stored(file: &str, format: &str) -> Result<Vec<f32>, refray::scene::xml::SceneError> {
    let body = format!(
        r#"<shape type="sphere"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"><string name="filename" value="{file}"/><string name="format" value="{format}"/></texture></bsdf></shape>"#
    );
    let s = load(&body)?;
    let Texture::Bitmap(b) = bitmap_of(&s) else {
        panic!("not a bitmap")
    };
    Ok(b.data.to_vec())
}

fn is_half(v: f32) -> bool {
    half::f16::from_f32(v).to_f32() == v
}

/// A bitmap's `format` is Mitsuba's storage precision: `auto` keeps 16-bit data in half
/// precision and 8-bit data as decoded bytes, `variant` keeps everything in f32 (16-bit data
/// not rounded), `float16`/`fp16` rounds everything to half after decoding, `uint8` is `auto`
/// for 8-bit data and refused for more bits; anything else is refused with Mitsuba's set.
#[test]
fn bitmap_format_sets_the_precision_texels_are_stored_in() {
    let auto16 = stored("textures/grey16.png", "auto").unwrap();
    let variant16 = stored("textures/grey16.png", "variant").unwrap();
    assert!(auto16.iter().all(|&v| is_half(v)));
    assert!(variant16.iter().any(|&v| !is_half(v)), "{variant16:?}");
    for (a, v) in auto16.iter().zip(&variant16) {
        assert_eq!(*a, half::f16::from_f32(*v).to_f32());
    }
    let auto8 = stored("textures/tiles.png", "auto").unwrap();
    assert_eq!(stored("textures/tiles.png", "uint8").unwrap(), auto8);
    assert_eq!(stored("textures/tiles.png", "variant").unwrap(), auto8);
    assert!(auto8.iter().any(|&v| !is_half(v)));
    let half8 = stored("textures/tiles.png", "fp16").unwrap();
    assert_eq!(half8, stored("textures/tiles.png", "float16").unwrap());
    for (h, a) in half8.iter().zip(&auto8) {
        assert_eq!(*h, half::f16::from_f32(*a).to_f32());
    }
    let exr = stored("textures/ramp.exr", "variant").unwrap();
    let exr_half = stored("textures/ramp.exr", "float16").unwrap();
    assert!(exr.iter().any(|&v| !is_half(v)));
    assert!(exr_half.iter().all(|&v| is_half(v)));

    for (file, needle) in [
        (
            "textures/grey16.png",
            "format=\"uint8\" on an image of more than 8 bits",
        ),
        (
            "textures/ramp.exr",
            "format=\"uint8\" on an image of more than 8 bits",
        ),
    ] {
        let e = stored(file, "uint8").unwrap_err();
        assert!(e.to_string().contains(needle), "{e}");
    }
    let e = stored("textures/tiles.png", "half").unwrap_err();
    assert_eq!(e.kind, SceneErrorKind::InvalidValue);
    assert!(
        e.to_string()
            .contains("unknown format \"half\"; Mitsuba's are auto, variant, float16"),
        "{e}"
    );
}
