//! Crop windows render exactly the pixels of the full image, and merged tiles equal it bitwise.

mod common;

use glam::{Affine3A, Vec3};
use refray::accel::{self, AccelKind};
use refray::assemble::{Tile, merge};
use refray::bsdf::Bsdf;
use refray::camera::{Camera, FovAxis};
use refray::light::{Background, PointLight};
use refray::output;
use refray::render::{Image, RenderSettings, Window, render};
use refray::scene::{Scene, Shape};
use refray::shape::{Primitive, Sphere};

fn test_scene() -> Scene {
    let cam = Camera::new(
        Affine3A::from_translation(Vec3::new(0.0, 0.0, -5.0)),
        37,
        23,
        60.0,
        FovAxis::X,
        1e-2,
        1e4,
    );
    let prims = vec![
        Primitive::Sphere(Sphere {
            center: Vec3::ZERO,
            radius: 1.0,
        }),
        Primitive::Sphere(Sphere {
            center: Vec3::new(1.2, 0.5, 1.0),
            radius: 0.8,
        }),
    ];
    Scene {
        camera: cam,
        samples_per_axis: 2,
        max_depth: 5,
        prim_shape: vec![0, 1],
        primitives: prims,
        shapes: vec![
            Shape {
                name: "glass".into(),
                bsdf: 0,
                flip_normals: false,
                first_prim: 0,
                vertex_normals: None,
                uv: refray::scene::SurfaceUv::Barycentric,
                attributes: Vec::new(),
            },
            Shape {
                name: "matte".into(),
                bsdf: 1,
                flip_normals: false,
                first_prim: 1,
                vertex_normals: None,
                uv: refray::scene::SurfaceUv::Barycentric,
                attributes: Vec::new(),
            },
        ],
        bsdfs: vec![
            Bsdf::Dielectric {
                eta: 1.5,
                specular_reflectance: Vec3::ONE.into(),
                specular_transmittance: Vec3::ONE.into(),
            },
            Bsdf::Diffuse {
                reflectance: Vec3::new(0.7, 0.3, 0.2).into(),
            },
        ],
        lights: vec![
            PointLight {
                position: Vec3::new(0.0, 3.0, -3.0),
                intensity: Vec3::splat(10.0),
            }
            .into(),
        ],
        background: Background::Constant(Vec3::new(0.1, 0.2, 0.3)),
        notes: vec![],
    }
}

fn bits(img: &Image) -> Vec<u32> {
    img.pixels
        .iter()
        .flat_map(|p| p.to_array())
        .map(f32::to_bits)
        .collect()
}

#[test]
fn merged_crops_equal_the_full_render_bitwise() {
    let scene = test_scene();
    let accel = accel::build(AccelKind::Bvh, &scene.primitives).unwrap();
    let settings = |window| RenderSettings {
        samples_per_axis: 2,
        threads: Some(2),
        progress: false,
        window,
    };
    let (full, _) = render(&scene, accel.as_ref(), &settings(None)).unwrap();
    assert!(
        full.pixels.iter().any(|p| p.x > 0.12),
        "the lit matte sphere must show"
    );

    let dir = common::scratch_dir("tiles");
    // Uneven tiles that do not line up with the renderer's internal 16-pixel tiles.
    let windows = [
        Window {
            x: 0,
            y: 0,
            width: 20,
            height: 9,
        },
        Window {
            x: 20,
            y: 0,
            width: 17,
            height: 9,
        },
        Window {
            x: 0,
            y: 9,
            width: 37,
            height: 14,
        },
    ];
    let mut tiles = Vec::new();
    for (i, w) in windows.iter().enumerate() {
        let (img, _) = render(&scene, accel.as_ref(), &settings(Some(*w))).unwrap();
        let path = dir.join(format!("tile{i}.exr"));
        output::write_exr_window(&path, &img, *w, (37, 23)).unwrap();
        let (image, window, size) = output::read_exr_window(&path).unwrap();
        assert_eq!((window, size), (*w, (37, 23)));
        tiles.push(Tile {
            name: format!("tile{i}"),
            image,
            window,
            full: size,
        });
    }
    let merged = merge(&tiles).unwrap();
    assert_eq!(bits(&merged), bits(&full));
    std::fs::remove_dir_all(&dir).unwrap();
}
