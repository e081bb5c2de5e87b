//! Scenes that must load, and what they must load as: the seed room, `-D` overrides, transform
//! order, rectangle normals, sphere baking, OBJ normals and sample-count rounding.

mod common;

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3, Vec3};
use refray::bsdf::Bsdf;
use refray::camera::Projection;
use refray::filter::Filter;
use refray::light::{Background, Light, PointLight};
use refray::scene::Scene;
use refray::scene::xml::{load_file, load_str, samples_per_axis};
use refray::shape::{Primitive, Triangle};

fn seed_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/seed-room.xml")
}

/// A minimal valid scene around `body`.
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

fn load(text: &str) -> Scene {
    load_str(text, Path::new("."), "test.xml", &[]).unwrap_or_else(|e| panic!("{e}"))
}

fn triangle(s: &Scene, i: usize) -> Triangle {
    match &s.primitives[i] {
        Primitive::Triangle(t) => *t,
        other => panic!("primitive {i} is {other:?}"),
    }
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

#[test]
fn seed_room_loads_as_written() {
    let s = load_file(&seed_path(), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.primitives.len(), 17);
    assert_eq!(s.prim_shape.len(), 17);
    let spheres = s
        .primitives
        .iter()
        .filter(|p| matches!(p, Primitive::Sphere(_)))
        .count();
    assert_eq!(spheres, 3);
    let names: Vec<&str> = s.shapes.iter().map(|sh| sh.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "left_wall",
            "right_wall",
            "floor",
            "ceiling",
            "back_wall",
            "glass_sphere",
            "gold_sphere",
            "diffuse_sphere",
            "tetrahedron"
        ]
    );
    // Primitives are contiguous per shape and prim_shape agrees.
    let firsts: Vec<u32> = s.shapes.iter().map(|sh| sh.first_prim).collect();
    assert_eq!(firsts, [0, 2, 4, 6, 8, 10, 11, 12, 13]);
    for (i, &shape) in s.prim_shape.iter().enumerate() {
        let first = s.shapes[shape as usize].first_prim as usize;
        let next = s
            .shapes
            .get(shape as usize + 1)
            .map_or(17, |n| n.first_prim as usize);
        assert!((first..next).contains(&i));
    }

    // Camera: 960×640, vertical 75° → tan(fov_x/2) = tan(37.5°)·1.5.
    assert_eq!((s.camera.width, s.camera.height), (960, 640));
    let expected = (37.5f64.to_radians().tan() * 1.5).atan().to_degrees() * 2.0;
    let expected = (0.5 * (expected as f32)).to_radians().tan();
    let Projection::Perspective { tan_half_fov_x } = s.camera.projection else {
        panic!("a perspective camera")
    };
    assert!((tan_half_fov_x - expected).abs() < 1e-6);
    assert_eq!(s.camera.near_clip, 0.01);
    assert_eq!(s.camera.far_clip, 10000.0);
    let dir = s.camera.world_from_camera.transform_vector3(Vec3::Z);
    assert_eq!(dir, -Vec3::Z);
    assert_eq!(s.samples_per_axis, 4);
    assert_eq!(s.max_depth, 5);
    assert!(s.notes.is_empty(), "{:?}", s.notes);

    // Lights and background.
    assert_eq!(
        s.lights,
        [
            Light::Point(PointLight {
                position: Vec3::new(0.0, 9.0, -25.0),
                intensity: Vec3::splat(250.0)
            }),
            Light::Point(PointLight {
                position: Vec3::new(0.0, 9.0, -15.0),
                intensity: Vec3::splat(250.0)
            }),
        ]
    );
    assert_eq!(s.background, Background::Constant(Vec3::ZERO));

    // BSDFs.
    let bsdf = |name: &str| {
        s.bsdf(s.shapes.iter().position(|sh| sh.name == name).unwrap() as u32)
            .clone()
    };
    assert_eq!(
        bsdf("left_wall"),
        Bsdf::Diffuse {
            reflectance: Vec3::new(0.75, 0.15, 0.15).into()
        }
    );
    assert_eq!(
        bsdf("floor"),
        Bsdf::Diffuse {
            reflectance: Vec3::splat(0.75).into()
        }
    );
    assert_eq!(
        bsdf("glass_sphere"),
        Bsdf::Dielectric {
            eta: 1.5,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::ONE.into()
        }
    );
    assert_eq!(
        bsdf("gold_sphere"),
        Bsdf::Conductor {
            eta_k: Some((
                refray::conventions::get().conductors.gold.eta(),
                refray::conventions::get().conductors.gold.k()
            )),
            specular_reflectance: Vec3::ONE.into()
        }
    );
    assert_eq!(
        bsdf("tetrahedron"),
        Bsdf::Diffuse {
            reflectance: Vec3::new(0.94, 0.75, 0.31).into()
        }
    );

    // Spheres.
    let Primitive::Sphere(glass) = s.primitives[10] else {
        panic!()
    };
    assert_eq!(
        (glass.center, glass.radius),
        (Vec3::new(0.0, -8.0, -15.0), 2.0)
    );

    // Every wall faces into the room: its normal points towards the room's centre (0, 0, −15).
    for i in 0..10 {
        let t = triangle(&s, i);
        let c = (t.p[0] + t.p[1] + t.p[2]) / 3.0;
        assert!(
            t.geometric_normal().dot(Vec3::new(0.0, 0.0, -15.0) - c) > 0.0,
            "triangle {i}"
        );
    }
    let left = triangle(&s, 0);
    assert!(close(left.geometric_normal(), Vec3::X, 0.0));
    assert!(left.p.iter().all(|p| p.x == -15.0));

    // The tetrahedron: face normals (no vertex normals), pointing outwards.
    let tetra = &s.shapes[8];
    assert!(tetra.vertex_normals.is_none());
    let centroid = Vec3::new(2.0 + 7.0 + 2.0 - 3.0, -30.0, -95.0) / 4.0;
    for i in 13..17 {
        let t = triangle(&s, i);
        let c = (t.p[0] + t.p[1] + t.p[2]) / 3.0;
        assert!(
            t.geometric_normal().dot(c - centroid) > 0.0,
            "tetrahedron face {i}"
        );
    }
}

#[test]
fn defines_override_defaults() {
    let defines = [
        ("spp".to_string(), "9".to_string()),
        ("width".to_string(), "300".to_string()),
    ];
    let s = load_file(&seed_path(), &defines).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.samples_per_axis, 3);
    assert_eq!((s.camera.width, s.camera.height), (300, 640));
}

#[test]
fn parameters_substitute_longest_name_first_and_keep_escaped_dollars() {
    let s = load(&scene(
        r#"<default name="r" value="0.25"/>
        <default name="rr" value="0.5"/>
        <shape type="sphere" id="a\$r">
            <bsdf type="diffuse"><rgb name="reflectance" value="$r, $rr, 1"/></bsdf>
        </shape>"#,
    ));
    assert_eq!(
        s.bsdf(0),
        &Bsdf::Diffuse {
            reflectance: Vec3::new(0.25, 0.5, 1.0).into()
        }
    );
    assert_eq!(s.shapes[0].name, "a$r");
}

#[test]
fn transforms_compose_in_document_order() {
    // M = S(2) · R_z(90°) · T(1, 0, 0): vertex 0 of the rectangle, (−1, −1, 0), goes to
    // (0, −1, 0), then (1, 0, 0), then (2, 0, 0); vertex 1, (1, −1, 0), to (2, −1, 0), (1, 2, 0),
    // (2, 4, 0).
    let s = load(&scene(
        r#"<shape type="rectangle">
            <transform name="to_world">
                <translate x="1"/>
                <rotate z="1" angle="90"/>
                <scale value="2"/>
            </transform>
        </shape>"#,
    ));
    let t0 = triangle(&s, 0); // Mitsuba's face (1, 2, 0)
    assert!(
        close(t0.p[2], Vec3::new(2.0, 0.0, 0.0), 1e-6),
        "{:?}",
        t0.p[2]
    );
    assert!(
        close(t0.p[0], Vec3::new(2.0, 4.0, 0.0), 1e-6),
        "{:?}",
        t0.p[0]
    );
    assert!(close(t0.geometric_normal(), Vec3::Z, 1e-6));

    // lookat composes too: a translate after a lookat moves the camera.
    let s = load(
        r#"<scene version="3.0.0"><integrator type="whitted"/>
        <sensor type="perspective">
            <transform name="to_world">
                <lookat origin="0, 0, 0" target="1, 0, 0" up="0, 1, 0"/>
                <translate x="0" y="5" z="0"/>
            </transform>
            <film type="hdrfilm"><rfilter type="box"/></film>
        </sensor></scene>"#,
    );
    let w = s.camera.world_from_camera;
    assert_eq!(w.transform_point3(Vec3::ZERO), Vec3::new(0.0, 5.0, 0.0));
    assert!(close(w.transform_vector3(Vec3::Z), Vec3::X, 1e-7));
}

/// Mitsuba's rectangle normal: normalize(M⁻ᵀ·ẑ).
fn mitsuba_normal(rows: [[f64; 3]; 3]) -> Vec3 {
    let m = DMat3::from_cols_array_2d(&rows).transpose();
    (m.inverse().transpose() * DVec3::Z).normalize().as_vec3()
}

#[test]
fn rectangle_normals_follow_the_inverse_transpose_even_when_mirrored() {
    let cases = [
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [[2.0, 0.5, 0.0], [0.0, 1.0, 0.3], [0.1, 0.0, 3.0]],
        // Mirrored (det < 0): a winding-only normal would point the other way.
        [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [[0.0, 2.0, 0.0], [1.0, 0.0, 0.0], [0.4, 0.0, 1.5]],
    ];
    for rows in cases {
        let m: Vec<String> = rows.iter().flatten().map(|v| v.to_string()).collect();
        let s = load(&scene(&format!(
            r#"<shape type="rectangle"><transform name="to_world"><matrix value="{}"/></transform></shape>"#,
            m.join(" ")
        )));
        let expected = mitsuba_normal(rows);
        let (t0, t1) = (triangle(&s, 0), triangle(&s, 1));
        for t in [t0, t1] {
            assert!(
                close(t.geometric_normal(), expected, 1e-6),
                "{rows:?}: {:?}",
                t.geometric_normal()
            );
        }
        // The shared diagonal uses bit-identical vertices in both triangles.
        let shared = t0.p.iter().filter(|p| t1.p.contains(p)).count();
        assert_eq!(shared, 2, "{rows:?}");
        assert!(s.shapes[0].vertex_normals.is_none());
    }
}

#[test]
fn spheres_bake_center_radius_and_to_world() {
    let s = load(&scene(
        r#"<shape type="sphere">
            <point name="center" value="1, 0, 0"/>
            <float name="radius" value="0.5"/>
            <transform name="to_world"><rotate y="1" angle="90"/><scale value="4"/><translate z="3"/></transform>
        </shape>
        <shape type="sphere">
            <transform name="to_world"><scale x="-2" y="2" z="2"/></transform>
        </shape>"#,
    ));
    // M = T(0,0,3) · S(4) · R_y(90°) · T(1,0,0) · S(0.5): centre R_y(90°)·(1,0,0) = (0,0,−1) → ×4 → +3.
    let Primitive::Sphere(a) = s.primitives[0] else {
        panic!()
    };
    assert!(
        close(a.center, Vec3::new(0.0, 0.0, -1.0), 1e-6),
        "{:?}",
        a.center
    );
    assert!((a.radius - 2.0).abs() < 1e-6);
    assert!(!s.shapes[0].flip_normals);
    // A mirroring transform flips the normals, as Mitsuba's decomposition does.
    let Primitive::Sphere(b) = s.primitives[1] else {
        panic!()
    };
    assert_eq!((b.center, b.radius), (Vec3::ZERO, 2.0));
    assert!(s.shapes[1].flip_normals);
}

#[test]
fn shapes_without_bsdf_get_mitsubas_default_diffuse_and_refs_are_shared() {
    let s = load(&scene(
        r#"<shape type="sphere"/>
        <shape type="sphere"><ref id="m"/></shape>
        <shape type="sphere"><ref name="bsdf" id="m"/></shape>
        <bsdf type="twosided" id="m"><bsdf type="conductor"/></bsdf>"#,
    ));
    assert_eq!(
        s.bsdf(0),
        &Bsdf::Diffuse {
            reflectance: Vec3::splat(0.5).into()
        }
    );
    assert_eq!(s.shapes[1].bsdf, s.shapes[2].bsdf);
    let mirror = Bsdf::Conductor {
        eta_k: None,
        specular_reflectance: Vec3::ONE.into(),
    };
    assert_eq!(
        s.bsdf(1),
        &Bsdf::TwoSided {
            front: Box::new(mirror.clone()),
            back: Box::new(mirror)
        }
    );
}

#[test]
fn named_iors_and_float_colors() {
    let s = load(&scene(
        r#"<shape type="sphere"><bsdf type="dielectric"><string name="int_ior" value="Diamond"/>
            <string name="ext_ior" value="water"/><float name="specular_transmittance" value="0.5"/></bsdf></shape>
        <shape type="sphere"><bsdf type="dielectric"/></shape>"#,
    ));
    let Bsdf::Dielectric {
        eta,
        specular_transmittance,
        ..
    } = s.bsdf(0).clone()
    else {
        panic!()
    };
    assert_eq!(eta, 2.419f32 / 1.333f32);
    assert_eq!(specular_transmittance, Vec3::splat(0.5).into());
    let Bsdf::Dielectric { eta, .. } = s.bsdf(1).clone() else {
        panic!()
    };
    assert_eq!(eta, 1.5046f32 / 1.000277f32);
}

#[test]
fn emitters_point_and_constant() {
    let s = load(&scene(
        r#"<emitter type="point"><transform name="to_world"><translate x="1" y="2" z="3"/></transform>
            <float name="intensity" value="7"/></emitter>
        <emitter type="point"/>
        <emitter type="constant"><rgb name="radiance" value="0.1, 0.2, 0.3"/></emitter>"#,
    ));
    assert_eq!(
        s.lights,
        [
            Light::Point(PointLight {
                position: Vec3::new(1.0, 2.0, 3.0),
                intensity: Vec3::splat(7.0)
            }),
            Light::Point(PointLight {
                position: Vec3::ZERO,
                intensity: Vec3::ONE
            }),
        ]
    );
    assert_eq!(s.background, Background::Constant(Vec3::new(0.1, 0.2, 0.3)));
}

#[test]
fn sample_count_rounds_up_to_a_square_with_a_note() {
    let s = load(
        r#"<scene version="3.0.0"><integrator type="whitted"/>
        <sensor type="perspective">
            <sampler type="independent"><integer name="sample_count" value="10"/></sampler>
            <film type="hdrfilm"><rfilter type="box"/></film>
        </sensor></scene>"#,
    );
    assert_eq!(s.samples_per_axis, 4);
    assert_eq!(samples_per_axis(10), 4);
    assert_eq!(s.notes.len(), 1);
    assert!(
        s.notes[0]
            .contains("sample_count 10 rounded up to 16 = 4×4, as Mitsuba's stratified sampler"),
        "{:?}",
        s.notes
    );
    assert!(s.notes[0].starts_with("test.xml:3:13:"), "{:?}", s.notes);
    // Without a sampler: Mitsuba's independent sampler with 4 samples.
    assert_eq!(load(&scene("")).samples_per_axis, 2);
}

#[test]
fn camera_defaults_follow_mitsuba() {
    let s = load(&scene(""));
    assert_eq!((s.camera.width, s.camera.height), (768, 576));
    // No fov: a 50 mm lens on 36 × 24 mm, along the diagonal.
    let diag = 2.0 * (43.266615305567875f64 / 100.0).atan();
    let aspect = 768.0 / 576.0f64;
    let width = 2.0 * (0.5 * diag).tan() / (1.0 + 1.0 / (aspect * aspect)).sqrt();
    let x_fov = (2.0 * (0.5 * width).atan()).to_degrees() as f32;
    let Projection::Perspective { tan_half_fov_x } = s.camera.projection else {
        panic!("a perspective camera")
    };
    assert!((tan_half_fov_x - (0.5 * x_fov).to_radians().tan()).abs() < 1e-6);
    assert_eq!(s.max_depth, 5);
}

/// Every metal of the scene files has the η and k of `conventions.json`, which the Fresnel
/// tests, `examples/fresnel_curves.rs` and `validation/fresnel_curves.py` use; a metal sphere is
/// named after its metal (`gold_sphere`). A metal given by Mitsuba's material name (`Au`) is
/// named `material-Au…` and has that material's RGB η and k.
#[test]
fn scene_metals_are_the_conventions_metals() {
    let metals = refray::conventions::get().conductors.all();
    let mut seen = 0;
    for entry in std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "xml") {
            continue;
        }
        let s = load_file(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
        for shape in &s.shapes {
            let Bsdf::Conductor {
                eta_k: Some((eta, k)),
                ..
            } = s.bsdfs[shape.bsdf as usize]
            else {
                continue;
            };
            // A conductor given by Mitsuba's material name is named `material-<Name>…`.
            if let Some(rest) = shape.name.strip_prefix("material-") {
                let material = rest.split(['-', '_']).next().unwrap();
                let named = refray::scene::ior::conductor_ior(material)
                    .unwrap_or_else(|| panic!("{}: no material {material}", path.display()));
                assert_eq!((eta, k), named, "{}: {}", path.display(), shape.name);
                seen += 1;
                continue;
            }
            let (name, metal) = metals
                .iter()
                .find(|(name, _)| shape.name.starts_with(name))
                .unwrap_or_else(|| panic!("{}: {} is no known metal", path.display(), shape.name));
            assert_eq!(
                (eta, k),
                (metal.eta(), metal.k()),
                "{}: {name}",
                path.display()
            );
            seen += 1;
        }
    }
    assert!(seen >= metals.len(), "every metal is in a scene");
}

#[test]
fn obj_vertex_normals_are_computed_weighted_and_transformed() {
    let dir = common::scratch_dir("normals");
    // A square pyramid without normals, split into groups (ignored, as by Mitsuba) and a quad base.
    std::fs::write(
        dir.join("pyramid.obj"),
        "v 0 0 1\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\ng sides\nf 1 2 3\nf 1 3 4\ng more\nf 1 4 5\nf 1 5 2\nf 2 5 4 3\n",
    )
    .unwrap();
    // Vertex normals given in the file, under a mirroring transform.
    std::fs::write(
        dir.join("flat.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n",
    )
    .unwrap();
    let text = scene(
        r#"<shape type="obj"><string name="filename" value="pyramid.obj"/></shape>
        <shape type="obj"><string name="filename" value="flat.obj"/>
            <transform name="to_world"><scale x="-1"/></transform></shape>"#,
    );
    let s = load_str(&text, &dir, "test.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.shapes[0].first_prim, 0);
    assert_eq!(s.shapes[1].first_prim, 6); // 4 sides + a quad split into 2
    let normals = s.shapes[0].vertex_normals.as_ref().unwrap();
    // The apex is shared by four symmetric faces: its normal is +z.
    assert!(close(normals[0][0], Vec3::Z, 1e-6), "{:?}", normals[0][0]);
    // A base corner: the base face (normal −z, angle 90°) and two sides (angle θ each).
    let side_n = DVec3::new(0.0, -1.0, 1.0).normalize(); // face 1 2 3
    let other_n = DVec3::new(-1.0, 0.0, 1.0).normalize(); // face 1 5 2
    let e1 = DVec3::new(0.0, 0.0, 1.0) - DVec3::new(-1.0, -1.0, 0.0);
    let theta = e1.normalize().dot(DVec3::X).acos();
    let sum = (side_n + other_n) * theta - DVec3::Z * std::f64::consts::FRAC_PI_2;
    let expected = sum.normalize().as_vec3();
    assert!(
        close(normals[0][1], expected, 1e-6),
        "{:?} vs {expected:?}",
        normals[0][1]
    );
    // The fan of the quad base (2 5 4 3) → (2 5 4), (2 4 3), wound as in the file: normal −z.
    assert!(close(triangle(&s, 4).geometric_normal(), -Vec3::Z, 1e-6));
    assert!(close(triangle(&s, 5).geometric_normal(), -Vec3::Z, 1e-6));

    // Mirrored: the face normal turns with the winding, the file normal by M⁻ᵀ stays +z.
    let flat = triangle(&s, 6);
    assert!(close(flat.geometric_normal(), -Vec3::Z, 1e-6));
    assert_eq!(
        s.shapes[1].vertex_normals.as_ref().unwrap()[0],
        [Vec3::Z; 3]
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_shipped_scene_loads() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "xml") {
            let s = load_file(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
            assert!(!s.primitives.is_empty(), "{}", path.display());
            count += 1;
        }
    }
    assert!(count >= 1);
}

/// A film's filter as Mitsuba reads it: its default is the gaussian (σ = 0.5), also for a
/// sensor without a film; a radius of exactly ½ is Mitsuba's box special case.
#[test]
fn reconstruction_filters_and_their_defaults() {
    let with_sensor = |body: &str| {
        format!(
            r#"<scene version="3.0.0"><integrator type="whitted"/>
            <sensor type="perspective">{body}</sensor></scene>"#
        )
    };
    let filter = |body: &str| load(&with_sensor(body)).filter;
    let cases = [
        (
            r#"<film type="hdrfilm"><rfilter type="box"/></film>"#,
            Filter::Box,
        ),
        (r#"<film type="hdrfilm"/>"#, Filter::new_gaussian(0.5)),
        ("", Filter::new_gaussian(0.5)),
        (
            r#"<film type="hdrfilm"><rfilter type="gaussian"/></film>"#,
            Filter::new_gaussian(0.5),
        ),
        (
            r#"<film type="hdrfilm"><rfilter type="gaussian"><float name="stddev" value="0.3"/></rfilter></film>"#,
            Filter::new_gaussian(0.3),
        ),
        (
            r#"<film type="hdrfilm"><rfilter type="tent"/></film>"#,
            Filter::new_tent(1.0),
        ),
        (
            r#"<film type="hdrfilm"><rfilter type="tent"><float name="radius" value="1.5"/></rfilter></film>"#,
            Filter::new_tent(1.5),
        ),
        (
            r#"<film type="hdrfilm"><rfilter type="tent"><float name="radius" value="0.5"/></rfilter></film>"#,
            Filter::Box,
        ),
    ];
    for (body, want) in cases {
        assert_eq!(filter(body), want, "{body}");
    }
    assert!(matches!(Filter::new_gaussian(0.3), Filter::Gaussian(g) if g.radius == 1.2));
    // No film: Mitsuba's default size as well.
    let s = load(&with_sensor(""));
    assert_eq!((s.camera.width, s.camera.height), (768, 576));
}

/// The orthographic camera's rays for `scenes/orthographic-glass.xml` at 48 × 32, at four
/// raster positions, as Mitsuba 3.9.1's `sensor.sample_ray` (llvm_ad_rgb) gives them: origin,
/// direction and `maxt`.
#[test]
fn orthographic_rays_are_mitsubas() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/orthographic-glass.xml");
    let defines = [
        ("width".into(), "48".into()),
        ("height".into(), "32".into()),
    ];
    let s = load_file(&path, &defines).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        s.camera.projection,
        refray::camera::Projection::Orthographic
    );
    let d = Vec3::new(-0.394_055_22, -0.472_866_24, -0.788_110_44);
    for ((px, py), o) in [
        ((0.0, 0.0), [0.696_746_3, 6.525_835_5, 8.101_696]),
        ((48.0, 32.0), [6.909_198_8, 3.001_298_4, 7.110_193]),
        ((12.25, 7.75), [2.271_201_6, 5.672_236_4, 7.826_628_7]),
        ((24.0, 16.0), [3.802_972_3, 4.763_567, 7.605_944_6]),
    ] {
        let (ray, t_max) = s.camera.generate_ray(px, py);
        assert!(
            (ray.o - Vec3::from(o)).length() < 2e-6,
            "({px}, {py}): {:?}",
            ray.o
        );
        assert!((ray.d - d).length() < 1e-6, "({px}, {py}): {:?}", ray.d);
        assert_eq!(t_max, 39.5);
    }
}

/// Mitsuba's `cylinder` from p0, p1, radius (its frame from `coordinate_system(d̂)`) and `disk`
/// under `to_world` and `flip_normals`: where they are hit, their normals and uv.
#[test]
fn disks_and_cylinders_load_as_mitsuba_places_them() {
    let s = load(&scene(
        r#"<shape type="cylinder">
            <point name="p0" x="1" y="0" z="0"/><point name="p1" x="1" y="0" z="2"/>
            <float name="radius" value="0.5"/>
        </shape>
        <shape type="disk">
            <boolean name="flip_normals" value="true"/>
            <transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        </shape>"#,
    ));
    assert_eq!(s.primitives.len(), 2);
    let hit_of = |o: Vec3, d: Vec3| {
        let ray = refray::ray::Ray::new(o, d);
        let pre = refray::shape::TriRay::new(d);
        let (i, h) = s
            .primitives
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.intersect(&ray, &pre, f32::INFINITY).map(|h| (i, h)))
            .min_by(|a, b| a.1.t.total_cmp(&b.1.t))
            .expect("a hit");
        let hit = refray::accel::Hit {
            prim: i as u32,
            hit: h,
        };
        (i, h.t, s.interaction(&ray, &hit))
    };
    // The cylinder from outside: radius 0.5 about x = 1, outward normal.
    let (i, t, it) = hit_of(Vec3::new(3.0, 0.0, 1.0), -Vec3::X);
    assert_eq!((i, t), (0, 1.5));
    assert!(close(it.n_geo, Vec3::X, 1e-6), "{:?}", it.n_geo);
    let Primitive::Cylinder(c) = &s.primitives[0] else {
        panic!()
    };
    // coordinate_system(ẑ) = (x̂, ŷ): u = 0 towards +x, v = z / |p1 − p0|.
    assert!((c.uv(it.p) - glam::Vec2::new(0.0, 0.5)).length() < 1e-6);
    let (_, _, it) = hit_of(Vec3::new(1.0, 3.0, 0.5), -Vec3::Y);
    assert!((c.uv(it.p) - glam::Vec2::new(0.25, 0.25)).length() < 1e-6);
    // From inside, through the open end: the inner wall, normal still outward.
    let (i, _, it) = hit_of(Vec3::new(1.0, 0.0, 1.0), Vec3::Y);
    assert_eq!(i, 0);
    assert!(close(it.n_geo, Vec3::Y, 1e-6));
    // The disk: the plane y = −1, radius 2, normal +y flipped to −y.
    let (i, t, it) = hit_of(Vec3::new(-1.0, 3.0, 0.0), -Vec3::Y);
    assert_eq!((i, t), (1, 4.0));
    assert!(close(it.n_geo, -Vec3::Y, 1e-6), "{:?}", it.n_geo);
    let Primitive::Disk(d) = &s.primitives[1] else {
        panic!()
    };
    // uv = (r, φ/2π) in the object frame (object y is world −z after the rotation).
    assert!(
        (d.uv(it.p) - glam::Vec2::new(0.5, 0.5)).length() < 1e-6,
        "{}",
        d.uv(it.p)
    );
}

/// The loader's table of face normals holds each triangle's `geometric_normal`, and a hit
/// read through it is the hit computed without it, bit for bit (a scene whose table is empty
/// or short computes the normal per hit).
#[test]
fn face_normal_table_gives_the_computed_hit() {
    let s = load_file(&seed_path(), &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.face_normals.len(), s.primitives.len());
    let mut without = s.clone();
    without.face_normals.truncate(5);
    let bits = |it: &refray::scene::Interaction| {
        [it.p, it.p_error, it.n_geo, it.n_shading].map(|v| v.to_array().map(f32::to_bits))
    };
    let mut triangles = 0;
    for (i, p) in s.primitives.iter().enumerate() {
        let Primitive::Triangle(t) = p else {
            assert_eq!(s.face_normals[i], Vec3::ZERO);
            continue;
        };
        triangles += 1;
        assert_eq!(
            s.face_normals[i].to_array(),
            t.geometric_normal().to_array()
        );
        // A ray from the camera's side onto the triangle's centroid, and one onto a corner.
        for (b1, b2) in [(1.0 / 3.0, 1.0 / 3.0), (0.1, 0.7)] {
            let target = (1.0 - b1 - b2) * t.p[0] + b1 * t.p[1] + b2 * t.p[2];
            let o = target + t.geometric_normal() * 0.5;
            let ray = refray::ray::Ray::new(o, (target - o).normalize());
            let pre = refray::shape::TriRay::new(ray.d);
            let h = t
                .intersect(&ray, &pre, f32::INFINITY)
                .expect("aimed at the triangle");
            let hit = refray::accel::Hit {
                prim: i as u32,
                hit: h,
            };
            let (a, b) = (s.interaction(&ray, &hit), without.interaction(&ray, &hit));
            assert_eq!(bits(&a), bits(&b), "triangle {i}");
            assert_eq!(
                (a.shape, a.local_prim, a.uv, a.bary),
                (b.shape, b.local_prim, b.uv, b.bary)
            );
        }
    }
    assert!(triangles > 5, "the truncated table leaves triangles out");
}

/// A delta light written inside a shape is what Mitsuba 3.9.1's scene makes of it: one of the
/// scene's lights, where the shape stands among the scene's elements, placed by its own
/// `to_world` (not the shape's); the shape keeps its BSDF, or without one gets Mitsuba's black
/// diffuse (reflectance 0) instead of the default 0.5.
#[test]
fn a_delta_light_inside_a_shape_is_a_scene_light() {
    let spot = r#"<emitter type="spot">
            <transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0"/></transform>
            <rgb name="intensity" value="7"/>
        </emitter>"#;
    let point = r#"<emitter type="point"><point name="position" x="1" y="2" z="3"/></emitter>"#;
    let sphere = |inner: &str| {
        format!(
            r#"<shape type="sphere"><transform name="to_world"><translate x="5"/></transform>{inner}</shape>"#
        )
    };
    let nested = load(&scene(&format!(
        "{point}{}<shape type=\"rectangle\"/>",
        sphere(spot)
    )));
    let flat = load(&scene(&format!(
        "{point}{}{spot}<shape type=\"rectangle\"/>",
        sphere("")
    )));
    assert_eq!(nested.lights, flat.lights);
    assert!(matches!(nested.lights[1], Light::Spot(_)));
    let black = Bsdf::Diffuse {
        reflectance: Vec3::ZERO.into(),
    };
    assert_eq!(nested.bsdf(0), &black);
    assert_eq!(nested.bsdf(1), flat.bsdf(1));
    assert_ne!(flat.bsdf(0), &black);
    // With a BSDF of its own the shape keeps it.
    let own = load(&scene(&sphere(&format!(
        r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.25"/></bsdf>{spot}"#
    ))));
    assert_eq!(
        own.bsdf(0),
        &Bsdf::Diffuse {
            reflectance: Vec3::splat(0.25).into()
        }
    );
    assert_eq!(own.lights.len(), 1);
}
