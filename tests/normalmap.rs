//! Mitsuba's `normalmap` BSDF wrapper: what the loader makes of it and refuses, the frame it
//! perturbs (the shapes' tangents), values checked against Mitsuba 3.9.1 itself (its
//! `scalar_rgb` variant: `bsdf.eval` and `bsdf.sample` at a `rectangle` hit), and a flat map
//! changing no bit of an image.

mod common;

use std::path::Path;

use glam::{Vec2, Vec3};
use refray::accel::{self, AccelKind};
use refray::bsdf::{Bsdf, Scatter, diffuse_parts_eval};
use refray::fresnel::Exact;
use refray::ray::Ray;
use refray::scene::Scene;
use refray::scene::xml::{SceneErrorKind, load_str};
use refray::texture::TexPoint;

fn load(body: &str) -> Result<Scene, refray::scene::xml::SceneError> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    load_str(&common::lit_scene(body), &dir, "test.xml", &[])
}

/// A rectangle (Mitsuba's frame there: s = +x, t = +y, n = +z) with `bsdf`.
fn on_rectangle(bsdf: &str) -> Scene {
    load(&format!(r#"<shape type="rectangle">{bsdf}</shape>"#)).unwrap()
}

/// A constant map whose normal is (0.6, 0, 0.8) in the shading frame.
const TILTED: &str = r#"<rgb name="normalmap" value="0.8, 0.5, 0.9"/>"#;
const GREY: &str = r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>"#;

fn at_rectangle() -> TexPoint<'static> {
    TexPoint {
        uv: Vec2::new(0.55, 0.6),
        mesh: None,
        tangents: Some([Vec3::X, Vec3::Y]),
        derivs: None,
    }
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 2e-5 * b.abs().max(1e-3)
}

/// The diffuse value (cosine included) of `s` towards `wi`.
fn diffuse_value(s: &Scatter, wi: Vec3) -> Vec3 {
    match s {
        Scatter::Mixed { diffuse, .. } => diffuse_parts_eval(diffuse, wi, &Exact),
        Scatter::Black => Vec3::ZERO,
        other => panic!("a normal-mapped diffuse BSDF scatters as Mixed, got {other:?}"),
    }
}

#[test]
fn loader_reads_mitsubas_defaults() {
    let s = on_rectangle(&format!(r#"<bsdf type="normalmap">{TILTED}{GREY}</bsdf>"#));
    let Bsdf::NormalMap {
        flip_invalid_normals,
        shadowing,
        nested,
        ..
    } = s.bsdf(0)
    else {
        panic!("{:?}", s.bsdf(0))
    };
    assert!(*flip_invalid_normals && *shadowing);
    assert!(matches!(**nested, Bsdf::Diffuse { .. }));
    let off = on_rectangle(&format!(
        r#"<bsdf type="normalmap"><boolean name="flip_invalid_normals" value="false"/>
        <boolean name="use_shadowing_function" value="false"/>{TILTED}{GREY}</bsdf>"#
    ));
    assert!(matches!(
        off.bsdf(0),
        Bsdf::NormalMap {
            flip_invalid_normals: false,
            shadowing: false,
            ..
        }
    ));
    // A bitmap map, by reference, is read as the texture it is.
    let s = on_rectangle(
        r#"<bsdf type="normalmap"><texture type="bitmap" name="normalmap">
        <string name="filename" value="textures/bumps.png"/><boolean name="raw" value="true"/>
        </texture><bsdf type="conductor"/></bsdf>"#,
    );
    assert!(s.bsdf(0).uses_uv() && s.bsdf(0).uses_frame());
}

#[test]
fn loader_refuses_what_is_wrong() {
    let refused = |bsdf: &str, kind: SceneErrorKind, words: &str| {
        let e = load(&format!(r#"<shape type="rectangle">{bsdf}</shape>"#)).unwrap_err();
        assert_eq!(e.kind, kind, "{e}");
        assert!(e.to_string().contains(words), "{e}");
        assert!(e.to_string().contains("test.xml"), "{e}");
    };
    refused(
        &format!(r#"<bsdf type="normalmap">{GREY}</bsdf>"#),
        SceneErrorKind::Missing,
        "needs its map",
    );
    refused(
        &format!(r#"<bsdf type="normalmap">{TILTED}</bsdf>"#),
        SceneErrorKind::Missing,
        "needs the BSDF",
    );
    refused(
        &format!(r#"<bsdf type="normalmap">{TILTED}{GREY}{GREY}</bsdf>"#),
        SceneErrorKind::InvalidValue,
        "exactly one nested BSDF",
    );
    refused(
        &format!(
            r#"<bsdf type="normalmap">{TILTED}<bsdf type="normalmap">{TILTED}{GREY}</bsdf></bsdf>"#
        ),
        SceneErrorKind::Unsupported,
        "nested",
    );
    refused(
        &format!(r#"<bsdf type="normalmap">{TILTED}<float name="scale" value="2"/>{GREY}</bsdf>"#),
        SceneErrorKind::UnknownProperty,
        "scale",
    );
    refused(
        &format!(r#"<bsdf type="normalmap">{TILTED}<emitter type="point"/>{GREY}</bsdf>"#),
        SceneErrorKind::UnknownProperty,
        "unexpected",
    );
}

/// A mirror under a map tilted by atan(0.6/0.8) towards +x, seen straight from above,
/// reflects to 2(wo·m)m − wo = (0.96, 0, 0.28), weighed by the shadowing term (Mitsuba:
/// wo (0.96, 0, 0.28), weight 0.850524, pdf 1); with the tangents turned a quarter (s = +y)
/// the same map tilts towards +y.
#[test]
fn tilted_map_reflects_about_the_tilted_normal() {
    let s = on_rectangle(&format!(
        r#"<bsdf type="normalmap">{TILTED}<bsdf type="conductor"/></bsdf>"#
    ));
    let lobe = |tangents: [Vec3; 2]| {
        let at = TexPoint {
            tangents: Some(tangents),
            ..at_rectangle()
        };
        let Scatter::Specular {
            lobes: [Some(l), None],
        } = s.bsdf(0).scatter(Vec3::Z, Vec3::Z, at, &Exact)
        else {
            panic!()
        };
        l
    };
    let l = lobe([Vec3::X, Vec3::Y]);
    assert!(
        (l.wi - Vec3::new(0.96, 0.0, 0.28)).length() < 1e-6,
        "{}",
        l.wi
    );
    assert!(close(l.weight.x, 0.850_524), "{}", l.weight);
    let turned = lobe([Vec3::Y, -Vec3::X]);
    assert!(
        (turned.wi - Vec3::new(0.0, 0.96, 0.28)).length() < 1e-6,
        "{}",
        turned.wi
    );
}

/// Mitsuba's `eval` of the tilted map over a 0.5 diffuse seen from above: 0.157612 towards
/// the map's normal (0.6, 0, 0.8), 0.100871 towards (0, 0.6, 0.8), 0.0441313 towards
/// (−0.6, 0, 0.8); from behind a twosided one, the mirror images (the back's frame is the
/// front's with n negated); seen from (−0.9, 0, 0.436), where the map's normal faces away, its
/// tilt is mirrored (`flip_invalid_normals`): 0.127324 towards +z, 0.157612 towards
/// (−0.6, 0, 0.8); without the flip, the view is behind the map and nothing is reflected.
#[test]
fn diffuse_under_a_tilted_map_matches_mitsuba() {
    let s = on_rectangle(&format!(r#"<bsdf type="normalmap">{TILTED}{GREY}</bsdf>"#));
    let from_above = s.bsdf(0).scatter(Vec3::Z, Vec3::Z, at_rectangle(), &Exact);
    for (wi, want) in [
        (Vec3::new(0.6, 0.0, 0.8), 0.157_612),
        (Vec3::new(0.0, 0.6, 0.8), 0.100_871),
        (Vec3::new(-0.6, 0.0, 0.8), 0.044_131_3),
    ] {
        let f = diffuse_value(&from_above, wi);
        assert!(close(f.x, want), "towards {wi}: {f}, Mitsuba {want}");
    }

    let two = on_rectangle(&format!(
        r#"<bsdf type="twosided"><bsdf type="normalmap">{TILTED}{GREY}</bsdf></bsdf>"#
    ));
    let from_below = two
        .bsdf(0)
        .scatter(-Vec3::Z, Vec3::Z, at_rectangle(), &Exact);
    for (wi, want) in [
        (Vec3::new(0.6, 0.0, -0.8), 0.157_612),
        (Vec3::new(-0.6, 0.0, -0.8), 0.044_131_3),
    ] {
        let f = diffuse_value(&from_below, wi);
        assert!(
            close(f.x, want),
            "behind, towards {wi}: {f}, Mitsuba {want}"
        );
    }

    let wo = Vec3::new(-0.9, 0.0, 0.436).normalize();
    let flipped = s.bsdf(0).scatter(wo, Vec3::Z, at_rectangle(), &Exact);
    for (wi, want) in [(Vec3::Z, 0.127_324), (Vec3::new(-0.6, 0.0, 0.8), 0.157_612)] {
        let f = diffuse_value(&flipped, wi);
        assert!(
            close(f.x, want),
            "flipped, towards {wi}: {f}, Mitsuba {want}"
        );
    }
    let no_flip = on_rectangle(&format!(
        r#"<bsdf type="normalmap"><boolean name="flip_invalid_normals" value="false"/>{TILTED}{GREY}</bsdf>"#
    ));
    assert_eq!(
        no_flip.bsdf(0).scatter(wo, Vec3::Z, at_rectangle(), &Exact),
        Scatter::Black
    );
}

/// The tangents a hit carries are Mitsuba's `sh_frame.s`, `t`: along dp/du, `t = n × s`.
#[test]
fn hits_carry_the_shapes_tangents() {
    let tangents_at = |s: &Scene, o: Vec3, d: Vec3| {
        let accel = accel::build(AccelKind::Bvh, &s.primitives).unwrap();
        let ray = Ray::new(o, d);
        let hit = accel.intersect(&ray, f32::INFINITY).unwrap();
        let it = s.interaction(&ray, &hit);
        let [ts, tt] = s
            .tex_point(&it)
            .tangents
            .expect("a normal map needs tangents");
        (ts, tt, it.n_shading)
    };
    let map = format!(r#"<bsdf type="normalmap">{TILTED}{GREY}</bsdf>"#);
    // A rectangle turned a quarter about z: dp/du = M·(2, 0, 0) is +y.
    let s = load(&format!(
        r#"<shape type="rectangle"><transform name="to_world"><rotate z="1" angle="90"/></transform>{map}</shape>"#
    ))
    .unwrap();
    let (ts, tt, n) = tangents_at(&s, Vec3::new(0.1, 0.2, 1.0), -Vec3::Z);
    assert!(
        (ts - Vec3::Y).length() < 1e-6 && (tt - n.cross(ts)).length() < 1e-6,
        "{ts} {tt}"
    );
    // A sphere at its equator on +x: dp/du = 2π·(0, 1, 0)·r, along the parallel.
    let s = load(&format!(r#"<shape type="sphere">{map}</shape>"#)).unwrap();
    let (ts, _, n) = tangents_at(&s, Vec3::new(3.0, 0.0, 0.0), -Vec3::X);
    assert!(
        (ts - Vec3::Y).length() < 1e-6 && (n - Vec3::X).length() < 1e-6,
        "{ts}"
    );
    // A cylinder along z at (0, −1, z): dp/du = 2π·(−y, x, 0) = (2π, 0, 0).
    let s = load(&format!(r#"<shape type="cylinder">{map}</shape>"#)).unwrap();
    let (ts, _, _) = tangents_at(&s, Vec3::new(0.0, -3.0, 0.5), Vec3::Y);
    assert!((ts - Vec3::X).length() < 1e-6, "{ts}");
    // A disk: dp/du is radial.
    let s = load(&format!(r#"<shape type="disk">{map}</shape>"#)).unwrap();
    let (ts, _, _) = tangents_at(&s, Vec3::new(0.0, -0.5, 1.0), -Vec3::Z);
    assert!((ts + Vec3::Y).length() < 1e-6, "{ts}");
}

/// A map of normals (0, 0, 1) (texels (0.5, 0.5, 1)) leaves every pixel's bits as they are
/// without it, for diffuse, mirror, glass and twosided surfaces.
#[test]
fn a_flat_map_changes_no_bit() {
    let body = |wrap: &dyn Fn(&str) -> String| {
        format!(
            r#"<shape type="rectangle"><transform name="to_world"><scale value="3"/><rotate x="1" angle="-90"/><translate y="-0.5"/></transform>{}</shape>
            <shape type="sphere"><point name="center" x="-0.6" y="0" z="0"/><float name="radius" value="0.45"/>{}</shape>
            <shape type="sphere"><point name="center" x="0.6" y="0" z="0"/><float name="radius" value="0.45"/>{}</shape>
            <shape type="rectangle"><transform name="to_world"><scale value="0.4"/><translate z="-1"/></transform><bsdf type="twosided">{}</bsdf></shape>
            <emitter type="constant"><rgb name="radiance" value="0.2, 0.3, 0.4"/></emitter>"#,
            wrap(r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.5, 0.4"/></bsdf>"#),
            wrap(r#"<bsdf type="conductor"><string name="material" value="Au"/></bsdf>"#),
            wrap(r#"<bsdf type="dielectric"/>"#),
            wrap(r#"<bsdf type="diffuse"/>"#),
        )
    };
    let plain = load(&body(&|b: &str| b.to_string())).unwrap();
    let flat = load(&body(&|b: &str| {
        format!(r#"<bsdf type="normalmap"><rgb name="normalmap" value="0.5, 0.5, 1"/>{b}</bsdf>"#)
    }))
    .unwrap();
    let (a, b) = (common::image_bits(&plain, 2), common::image_bits(&flat, 2));
    assert!(
        a.iter().any(|&v| f32::from_bits(v) > 0.05),
        "the scene must show"
    );
    assert_eq!(a, b);
}
