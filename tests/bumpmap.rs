//! Mitsuba's `bumpmap` BSDF wrapper: what the loader makes of it and refuses, the normal a
//! linear height ramp gives (the analytic tilt), and a constant height map changing no bit of
//! an image of planes.

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Affine2, Vec2, Vec3};
use refray::bsdf::{Bsdf, Perturbation, Scatter};
use refray::fresnel::Exact;
use refray::scene::Scene;
use refray::scene::xml::{SceneErrorKind, load_str};
use refray::texture::{Bitmap, Filter, SurfaceDerivs, TexPoint, Texture, Wrap};

fn load_in(dir: &Path, body: &str) -> Result<Scene, refray::scene::xml::SceneError> {
    load_str(&common::lit_scene(body), dir, "test.xml", &[])
}

fn scenes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

const HEIGHTS: &str = r#"<texture type="bitmap" name="h"><string name="filename" value="textures/heights.png"/><boolean name="raw" value="true"/></texture>"#;
const GREY: &str = r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>"#;

#[test]
fn loader_reads_mitsubas_defaults_and_refuses_what_is_wrong() {
    let dir = scenes_dir();
    let s = load_in(
        &dir,
        &format!(r#"<shape type="rectangle"><bsdf type="bumpmap">{HEIGHTS}{GREY}</bsdf></shape>"#),
    )
    .unwrap();
    let Bsdf::NormalMap {
        map: Perturbation::Bump { scale, height },
        flip_invalid_normals: true,
        shadowing: true,
        nested,
    } = s.bsdf(0)
    else {
        panic!("{:?}", s.bsdf(0))
    };
    assert_eq!(*scale, 1.0);
    assert!(matches!(height, Texture::Bitmap(_)));
    assert!(matches!(**nested, Bsdf::Diffuse { .. }));
    assert!(s.bsdf(0).uses_uv() && s.bsdf(0).uses_frame());

    let refused = |body: &str, kind: SceneErrorKind, what: &str| {
        let e = load_in(&dir, &format!(r#"<shape type="rectangle">{body}</shape>"#)).unwrap_err();
        assert_eq!(e.kind, kind, "{e}");
        assert!(e.to_string().contains(what), "{e}");
    };
    refused(
        &format!(r#"<bsdf type="bumpmap"><texture type="checkerboard"/>{GREY}</bsdf>"#),
        SceneErrorKind::Unsupported,
        "must be a bitmap",
    );
    refused(
        &format!(r#"<bsdf type="bumpmap">{GREY}</bsdf>"#),
        SceneErrorKind::Missing,
        "height map",
    );
    refused(
        &format!(r#"<bsdf type="bumpmap">{HEIGHTS}</bsdf>"#),
        SceneErrorKind::Missing,
        "the BSDF it perturbs",
    );
    refused(
        &format!(
            r#"<bsdf type="bumpmap">{HEIGHTS}{}{GREY}</bsdf>"#,
            HEIGHTS.replace(r#"name="h""#, r#"name="h2""#)
        ),
        SceneErrorKind::InvalidValue,
        "exactly one texture",
    );
    refused(
        &format!(
            r#"<bsdf type="bumpmap">{HEIGHTS}<bsdf type="bumpmap">{HEIGHTS}{GREY}</bsdf></bsdf>"#
        ),
        SceneErrorKind::Unsupported,
        "nested",
    );
    refused(
        &format!(r#"<bsdf type="bumpmap"><float name="scale" value="inf"/>{HEIGHTS}{GREY}</bsdf>"#),
        SceneErrorKind::InvalidValue,
        "scale",
    );
}

/// A height ramp `h = 2(u − ¼)` between the centres of two texels (0 and 1), times `scale`,
/// on a plane with `dp_du = a·x̂`, `dp_dv = ŷ`, `n = ẑ`: `dp_du′ = (a, 0, g)`, so the normal
/// is `(−g, 0, a)/√(a² + g²)` with `g = 2·scale`, tilted by `atan(g/a)` against the slope; a
/// mirror seen from straight above reflects to `2(ẑ·m)m − ẑ`, or nowhere once that is below
/// the surface.
#[test]
fn a_linear_ramp_tilts_the_normal_by_the_analytic_amount() {
    let ramp = Texture::Bitmap(Arc::new(Bitmap {
        width: 2,
        height: 1,
        channels: 1,
        data: Arc::from(vec![0.0, 1.0]),
        filter: Filter::Bilinear,
        wrap: Wrap::Clamp,
        to_uv: Affine2::IDENTITY,
    }));
    for (a, scale) in [(1.0f32, 0.25f32), (2.0, 0.5), (0.5, -0.1), (0.5, -0.3)] {
        let at = TexPoint {
            uv: Vec2::new(0.4, 0.5),
            mesh: None,
            tangents: Some([Vec3::X, Vec3::Y]),
            derivs: Some(SurfaceDerivs {
                dp_du: Vec3::X * a,
                dp_dv: Vec3::Y,
                n: Vec3::Z,
                n_geo: Vec3::Z,
            }),
        };
        let g = 2.0 * scale;
        let expected = Vec3::new(-g, 0.0, a).normalize();
        let bump = Perturbation::Bump {
            height: ramp.clone(),
            scale,
        };
        let m = bump.local_normal(at, [Vec3::X, Vec3::Y], Vec3::Z).unwrap();
        assert!((m - expected).length() < 1e-6, "{m} {expected}");
        assert!((m.x.atan2(m.z) + g.atan2(a)).abs() < 1e-6);
        let mirror = Bsdf::NormalMap {
            map: bump,
            nested: Box::new(Bsdf::Conductor {
                eta_k: None,
                specular_reflectance: Vec3::ONE.into(),
            }),
            flip_invalid_normals: true,
            shadowing: false,
        };
        let got = mirror.scatter(Vec3::Z, Vec3::Z, at, &Exact);
        if g.atan2(a).abs() > std::f32::consts::FRAC_PI_4 {
            // Tilted past 45°, the reflection goes below the surface: nothing.
            assert_eq!(got, Scatter::Specular { lobes: [None; 2] });
            continue;
        }
        let Scatter::Specular {
            lobes: [Some(l), None],
        } = got
        else {
            panic!("{got:?}")
        };
        let wi = 2.0 * expected.z * expected - Vec3::Z;
        assert!((l.wi - wi).length() < 1e-5, "{} {wi}", l.wi);
    }
}

/// A height map of one value (a grey PNG) leaves every pixel's bits as they are without it,
/// on planes whose derivatives lie in the plane exactly: diffuse, mirror and the back of a
/// twosided sheet.
#[test]
fn a_constant_height_map_changes_no_bit() {
    let dir = std::env::temp_dir().join(format!("refray-bumpmap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    image::GrayImage::from_pixel(4, 3, image::Luma([140]))
        .save(dir.join("flat.png"))
        .unwrap();
    let body = |wrap: &dyn Fn(&str) -> String| {
        format!(
            r#"<shape type="rectangle"><transform name="to_world"><scale x="2" y="1.5"/><translate z="-1"/></transform>{}</shape>
            <shape type="rectangle"><transform name="to_world"><scale value="0.5"/><translate x="0.6" z="-0.5"/></transform>{}</shape>
            <shape type="rectangle"><transform name="to_world"><scale value="0.4"/><rotate y="1" angle="180"/><translate x="-0.5" z="-0.3"/></transform><bsdf type="twosided">{}</bsdf></shape>
            <emitter type="constant"><rgb name="radiance" value="0.2, 0.3, 0.4"/></emitter>"#,
            wrap(r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.5, 0.4"/></bsdf>"#),
            wrap(r#"<bsdf type="conductor"><string name="material" value="Au"/></bsdf>"#),
            wrap(r#"<bsdf type="diffuse"/>"#),
        )
    };
    let plain = load_in(&dir, &body(&|b: &str| b.to_string())).unwrap();
    let flat = load_in(
        &dir,
        &body(&|b: &str| {
            format!(
                r#"<bsdf type="bumpmap"><float name="scale" value="3"/><texture type="bitmap"><string name="filename" value="flat.png"/></texture>{b}</bsdf>"#
            )
        }),
    )
    .unwrap();
    let (a, b) = (common::image_bits(&plain, 2), common::image_bits(&flat, 2));
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        a.iter().any(|&v| f32::from_bits(v) > 0.05),
        "the scene must show"
    );
    assert_eq!(a, b);
}
