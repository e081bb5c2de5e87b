//! Whole-image checks against closed forms: scenes whose every pixel is known exactly.

use glam::{Affine3A, Vec3};
use refray::accel::{self, AccelKind};
use refray::bsdf::Bsdf;
use refray::camera::{Camera, FovAxis};
use refray::film::cell_centre;
use refray::filter::Filter;
use refray::light::{Background, PointLight};
use refray::render::{RenderSettings, render};
use refray::scene::{Scene, Shape};
use refray::shape::{Primitive, Sphere, Triangle};
use std::f32::consts::PI;

fn camera(origin: Vec3, target: Vec3, up: Vec3, w: u32, h: u32, fov_x: f32) -> Camera {
    // Mitsuba's default near plane, but never beyond a small scene.
    let near = (1e-2f32).min(0.01 * (target - origin).length());
    let dir = (target - origin).normalize();
    let x = up.cross(dir).normalize();
    let y = dir.cross(x);
    let m = Affine3A::from_cols(x.into(), y.into(), dir.into(), origin.into());
    // Mitsuba's default far plane (1e4) would clip the largest scene.
    let far = (1e4f32).max(1e3 * (target - origin).length());
    Camera::new(m, w, h, fov_x, FovAxis::X, near, far)
}

fn scene(
    camera: Camera,
    prims: Vec<Primitive>,
    bsdf: Bsdf,
    flip: bool,
    lights: Vec<PointLight>,
) -> Scene {
    let n = prims.len();
    Scene {
        camera,
        samples_per_axis: 1,
        filter: Filter::Box,
        sample_border: 0,
        max_depth: 5,
        prim_shape: vec![0; n],
        face_normals: refray::scene::face_normals(&prims),
        primitives: prims,
        shapes: vec![Shape {
            name: "s".into(),
            bsdf: 0,
            flip_normals: flip,
            first_prim: 0,
            vertex_normals: None,
            uv: refray::scene::SurfaceUv::Barycentric,
            attributes: Vec::new(),
        }],
        bsdfs: vec![bsdf],
        lights: lights.into_iter().map(Into::into).collect(),
        background: Background::Constant(Vec3::ZERO),
        notes: vec![],
        anchor: glam::DVec3::ZERO,
        loaded: Default::default(),
    }
}

fn settings(n: u32) -> RenderSettings {
    RenderSettings {
        samples_per_axis: n,
        threads: Some(2),
        progress: false,
        window: None,
    }
}

/// A point light at the centre of a diffuse sphere (normals flipped inwards), seen from inside:
/// every pixel is ρ·I/(π r²), whatever the direction, over scales from 1e-3 to 1e4.
#[test]
fn furnace_sphere_is_uniform() {
    for &r in &[1e-3f32, 1.0, 37.5, 1e4] {
        let c = Vec3::new(0.3, -0.2, 0.1) * r;
        let rho = Vec3::new(0.8, 0.5, 0.2);
        let intensity = Vec3::new(3.0, 2.0, 1.0);
        let cam = camera(
            c + Vec3::new(0.1, 0.2, 0.0) * r,
            c - Vec3::Z * (0.5 * r),
            Vec3::Y,
            48,
            32,
            120.0,
        );
        let s = scene(
            cam,
            vec![Primitive::Sphere(Sphere {
                center: c,
                radius: r,
            })],
            Bsdf::Diffuse {
                reflectance: rho.into(),
            },
            true,
            vec![PointLight {
                position: c,
                intensity,
            }],
        );
        let accel = accel::build(AccelKind::Bvh, &s.primitives).unwrap();
        let (img, _) = render(&s, accel.as_ref(), &settings(2)).unwrap();
        let expected = rho * intensity / (PI * r * r);
        for (i, p) in img.pixels.iter().enumerate() {
            let rel = ((*p - expected) / expected).abs().max_element();
            assert!(
                rel < 2e-5,
                "r = {r}, pixel {i}: {p} vs {expected} (rel {rel:e})"
            );
        }
    }
}

/// A diffuse square under a point light, seen from above with one sample per pixel: each pixel
/// is ρ/π · I · cos θ / d² at the point its centre ray hits, computed here independently.
#[test]
fn lit_plane_matches_closed_form() {
    let (w, h) = (64u32, 48u32);
    let fov_x = 60.0f32;
    let eye = Vec3::new(0.0, 10.0, 0.0);
    let cam = camera(eye, Vec3::ZERO, -Vec3::Z, w, h, fov_x);
    let half = 20.0;
    let q = [
        Vec3::new(-half, 0.0, -half),
        Vec3::new(half, 0.0, -half),
        Vec3::new(half, 0.0, half),
        Vec3::new(-half, 0.0, half),
    ];
    // Counter-clockwise seen from +y, so the normals point up at the camera.
    let prims = vec![
        Primitive::Triangle(Triangle {
            p: [q[0], q[3], q[2]],
        }),
        Primitive::Triangle(Triangle {
            p: [q[0], q[2], q[1]],
        }),
    ];
    let light = PointLight {
        position: Vec3::new(2.0, 3.0, -1.0),
        intensity: Vec3::splat(50.0),
    };
    let rho = Vec3::new(0.9, 0.6, 0.3);
    let s = scene(
        cam,
        prims,
        Bsdf::Diffuse {
            reflectance: rho.into(),
        },
        false,
        vec![light],
    );
    let accel = accel::build(AccelKind::Brute, &s.primitives).unwrap();
    let (img, _) = render(&s, accel.as_ref(), &settings(1)).unwrap();

    // Independent camera: looking down −y with up −z, so image right is +x and image up is −z.
    let tx = f64::from((0.5 * fov_x).to_radians().tan());
    let ty = tx * f64::from(h) / f64::from(w);
    let mut worst = 0.0f64;
    for y in 0..h {
        for x in 0..w {
            // The one camera sample of a pixel at 1 spp.
            let (px, py) = cell_centre(x, y, 0, 0, 1);
            let sx = (2.0 * f64::from(px) / f64::from(w) - 1.0) * tx;
            let sy = (1.0 - 2.0 * f64::from(py) / f64::from(h)) * ty;
            // d = right·sx + up·sy + dir, with right = +x, up = −z, dir = −y; hit y = 0 at t = 10.
            let hit = glam::DVec3::new(10.0 * sx, 0.0, -10.0 * sy);
            let to_l = light.position.as_dvec3() - hit;
            let d2 = to_l.length_squared();
            let cos = to_l.y / d2.sqrt();
            let expected =
                rho.as_dvec3() * (f64::from(light.intensity.x) * cos / d2 / std::f64::consts::PI);
            let got = img.get(x, y).as_dvec3();
            let rel = ((got - expected) / expected).abs().max_element();
            worst = worst.max(rel);
            assert!(rel < 1e-4, "pixel ({x}, {y}): {got} vs {expected}");
        }
    }
    assert!(worst > 0.0 || img.pixels.iter().all(|p| p.x > 0.0));
}

/// The same scene gives the same bits on 1 and 2 threads, and brute force equals the BVH.
#[test]
fn images_are_deterministic_across_threads_and_intersectors() {
    let cam = camera(Vec3::new(0.0, 1.0, 6.0), Vec3::ZERO, Vec3::Y, 40, 30, 50.0);
    let prims = vec![
        Primitive::Sphere(Sphere {
            center: Vec3::ZERO,
            radius: 1.0,
        }),
        Primitive::Sphere(Sphere {
            center: Vec3::new(1.5, 0.0, -1.0),
            radius: 0.7,
        }),
    ];
    let mut s = scene(
        cam,
        prims,
        Bsdf::Dielectric {
            eta: 1.5,
            specular_reflectance: Vec3::ONE.into(),
            specular_transmittance: Vec3::ONE.into(),
        },
        false,
        vec![],
    );
    s.background = Background::Constant(Vec3::new(0.2, 0.4, 0.8));
    let bvh = accel::build(AccelKind::Bvh, &s.primitives).unwrap();
    let brute = accel::build(AccelKind::Brute, &s.primitives).unwrap();
    let mut one = settings(3);
    one.threads = Some(1);
    let (a, _) = render(&s, bvh.as_ref(), &one).unwrap();
    let (b, _) = render(&s, bvh.as_ref(), &settings(3)).unwrap();
    let (c, _) = render(&s, brute.as_ref(), &settings(3)).unwrap();
    let bits = |img: &refray::render::Image| {
        img.pixels
            .iter()
            .flat_map(|p| p.to_array())
            .map(f32::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(bits(&a), bits(&c));
    // Glass in front of a blue background: something refracted must be visible and non-black.
    assert!(a.pixels.iter().any(|p| p.z > 0.1));
}
