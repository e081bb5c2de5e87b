//! Crop windows render exactly the pixels of the full image, and merged tiles equal it bitwise,
//! with the box filter and with the wider gaussian, tent, Mitchell and Lanczos filters (whose pixels also see the
//! samples of neighbouring pixels, inside and outside a crop window).

mod common;

use glam::{Affine3A, Vec3};
use refray::accel::{self, AccelKind};
use refray::assemble::{Tile, merge};
use refray::bsdf::Bsdf;
use refray::camera::{Camera, FovAxis};
use refray::film::Window;
use refray::filter::Filter;
use refray::light::{Background, PointLight};
use refray::output;
use refray::render::{Image, RenderSettings, render};
use refray::scene::{Scene, Shape};
use refray::shape::{Primitive, Sphere};

fn test_scene(filter: Filter, width: u32, height: u32) -> Scene {
    let cam = Camera::new(
        Affine3A::from_translation(Vec3::new(0.0, 0.0, -5.0)),
        width,
        height,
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
        filter,
        sample_border: 0,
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
        anchor: glam::DVec3::ZERO,
        face_normals: Vec::new(),
        loaded: Default::default(),
    }
}

fn bits(img: &Image) -> Vec<u32> {
    img.pixels
        .iter()
        .flat_map(|p| p.to_array())
        .map(f32::to_bits)
        .collect()
}

fn settings(n: u32, threads: usize, window: Option<Window>) -> RenderSettings {
    RenderSettings {
        samples_per_axis: n,
        threads: Some(threads),
        progress: false,
        window,
    }
}

/// Renders `scene` in the crop `windows`, writes and reads each as an EXR tile, merges them and
/// checks that the result equals the full render bit for bit; returns the full render.
fn crops_merge_to_the_full_render(scene: &Scene, n: u32, windows: &[Window], name: &str) -> Image {
    let accel = accel::build(AccelKind::Bvh, &scene.primitives).unwrap();
    let size = (scene.camera.width, scene.camera.height);
    let (full, _) = render(scene, accel.as_ref(), &settings(n, 2, None)).unwrap();
    assert!(
        full.pixels.iter().any(|p| p.x > 0.12),
        "the lit matte sphere must show"
    );
    let (one_thread, _) = render(scene, accel.as_ref(), &settings(n, 1, None)).unwrap();
    assert_eq!(bits(&one_thread), bits(&full), "1 vs 2 threads");

    let dir = common::scratch_dir(name);
    let mut tiles = Vec::new();
    for (i, w) in windows.iter().enumerate() {
        let (img, _) = render(scene, accel.as_ref(), &settings(n, 2, Some(*w))).unwrap();
        let path = dir.join(format!("tile{i}.exr"));
        output::write_exr_window(&path, &img, *w, size).unwrap();
        let (image, window, full_size) = output::read_exr_window(&path).unwrap();
        assert_eq!((window, full_size), (*w, size));
        tiles.push(Tile {
            name: format!("tile{i}"),
            image,
            window,
            full: full_size,
        });
    }
    let merged = merge(&tiles).unwrap();
    assert_eq!(bits(&merged), bits(&full));
    std::fs::remove_dir_all(&dir).unwrap();
    full
}

fn window(x: u32, y: u32, width: u32, height: u32) -> Window {
    Window {
        x,
        y,
        width,
        height,
    }
}

#[test]
fn merged_crops_equal_the_full_render_bitwise() {
    let scene = test_scene(Filter::Box, 37, 23);
    // Uneven tiles that do not line up with the renderer's internal 16-pixel tiles.
    let windows = [
        window(0, 0, 20, 9),
        window(20, 0, 17, 9),
        window(0, 9, 37, 14),
    ];
    crops_merge_to_the_full_render(&scene, 2, &windows, "tiles");
}

#[test]
fn filtered_crops_equal_the_full_render_bitwise() {
    // 70 pixels wide: the full render's internal 64-pixel tiles split it at x = 64, the crops
    // elsewhere; every crop edge has samples of the pixels beyond it within the filter's reach.
    let windows = [
        window(0, 0, 20, 9),
        window(20, 0, 50, 9),
        window(0, 9, 70, 1),
        window(0, 10, 33, 13),
        window(33, 10, 37, 13),
    ];
    for (filter, name) in [
        (Filter::new_gaussian(0.5), "tiles-gaussian"),
        (Filter::new_tent(1.3), "tiles-tent"),
        (Filter::new_mitchell(0.2, 0.4), "tiles-mitchell"),
        (Filter::new_lanczos(3), "tiles-lanczos"),
    ] {
        for n in [1, 3] {
            let mut scene = test_scene(filter, 70, 23);
            crops_merge_to_the_full_render(&scene, n, &windows, &format!("{name}-{n}"));
            // With Mitsuba's sample_border a crop at the film's edge also traces the samples
            // beyond it, and the crops still merge into the full render, bit for bit.
            scene.sample_border = filter.border_size();
            crops_merge_to_the_full_render(&scene, n, &windows, &format!("{name}-{n}-border"));
        }
    }
}

/// `sample_border` changes the pixels within the filter's reach of the film's edges, which
/// then also weigh the samples beyond the edge, and no other pixel.
#[test]
fn sample_border_changes_only_the_pixels_near_the_edges() {
    let (width, height) = (40, 23);
    let filter = Filter::new_gaussian(0.5);
    let mut plain = test_scene(filter, width, height);
    // The image plane shifted so that the spheres cross the film's edges.
    plain.camera = plain
        .camera
        .clone()
        .with_principal_point_offset([0.35, 0.3]);
    let mut bordered = plain.clone();
    bordered.sample_border = filter.border_size();
    assert_eq!(bordered.sample_border, 2);
    let accel = accel::build(AccelKind::Bvh, &plain.primitives).unwrap();
    let (a, _) = render(&plain, accel.as_ref(), &settings(2, 2, None)).unwrap();
    let (b, _) = render(&bordered, accel.as_ref(), &settings(2, 2, None)).unwrap();
    let reach = filter.reach();
    let mut changed = 0;
    for y in 0..height {
        for x in 0..width {
            let near_edge = x < reach || y < reach || x >= width - reach || y >= height - reach;
            let same = a.get(x, y).to_array().map(f32::to_bits)
                == b.get(x, y).to_array().map(f32::to_bits);
            assert!(near_edge || same, "pixel ({x}, {y}) is not near an edge");
            changed += usize::from(!same);
        }
    }
    // Where the spheres cross the edges the samples beyond them differ: those pixels change.
    assert!(changed > 0, "no edge pixel changed");
}

/// The filtered film from its definition: with one sample per pixel (at the pixel centre) the
/// box render holds each sample's radiance, and pixel p of the filtered render must be
/// `Σ_q w(p − q) L_q / Σ_q w(p − q)` over the film's pixels q with |p − q| ≤ reach per axis.
#[test]
fn filtered_pixels_are_normalised_weighted_sums_of_the_samples() {
    let (width, height) = (40, 23);
    let accel_for = |s: &Scene| accel::build(AccelKind::Bvh, &s.primitives).unwrap();
    let box_scene = test_scene(Filter::Box, width, height);
    let (samples, _) = render(
        &box_scene,
        accel_for(&box_scene).as_ref(),
        &settings(1, 2, None),
    )
    .unwrap();
    for filter in [
        Filter::new_gaussian(0.5),
        Filter::new_tent(1.3),
        Filter::new_gaussian(0.9),
        // Negative lobes. (Not lanczos or catmullrom: both interpolate, with weights 1 at 0
        // and 0 at the other whole-pixel offsets of one sample per pixel, so their images
        // would be the box render.)
        Filter::new_mitchell(0.2, 0.4),
    ] {
        let scene = test_scene(filter, width, height);
        let (img, _) = render(&scene, accel_for(&scene).as_ref(), &settings(1, 2, None)).unwrap();
        let reach = i64::from(filter.reach());
        let mut max_rel = 0.0f64;
        for y in 0..i64::from(height) {
            for x in 0..i64::from(width) {
                let (mut sum, mut weights) = (glam::DVec3::ZERO, 0.0);
                for qy in (y - reach).max(0)..=(y + reach).min(i64::from(height) - 1) {
                    for qx in (x - reach).max(0)..=(x + reach).min(i64::from(width) - 1) {
                        let w = f64::from(filter.eval((x - qx) as f32))
                            * f64::from(filter.eval((y - qy) as f32));
                        sum += samples.get(qx as u32, qy as u32).as_dvec3() * w;
                        weights += w;
                    }
                }
                let want = sum / weights;
                let got = img.get(x as u32, y as u32).as_dvec3();
                let rel = (got - want).abs().max_element() / want.abs().max_element().max(1e-3);
                max_rel = max_rel.max(rel);
            }
        }
        assert!(
            max_rel < 1e-6,
            "{filter:?}: largest relative difference {max_rel}"
        );
        // And the filter did something: the image is not the box render.
        assert_ne!(bits(&img), bits(&samples), "{filter:?}");
    }
}

/// A box-filtered pixel is the mean of its N×N cell-centre samples, each traced alone, summed
/// in f64 in sample order (row j, then column i), bit for bit: with N² samples that do not
/// divide the renderer's chunks of samples traced together (N = 3), and with more samples than
/// a chunk, so that pixels span two chunks (N = 17).
#[test]
fn box_pixels_are_sums_of_their_samples_in_order() {
    use refray::film::cell_centre;
    use refray::integrator::{RayCounts, Robust, Whitted};
    let (width, height) = (7, 3);
    let scene = test_scene(Filter::Box, width, height);
    let accel = accel::build(AccelKind::Bvh, &scene.primitives).unwrap();
    let whitted = Whitted::new(&scene, accel.as_ref(), Robust);
    for n in [3, 17] {
        let (img, _) = render(&scene, accel.as_ref(), &settings(n, 2, None)).unwrap();
        let mut counts = RayCounts::default();
        for y in 0..height {
            for x in 0..width {
                let mut sum = glam::DVec3::ZERO;
                for j in 0..n {
                    for i in 0..n {
                        let (px, py) = cell_centre(x, y, i, j, n);
                        let (ray, t_max) = scene.camera.generate_ray(px, py);
                        sum += whitted.camera_radiance(&ray, t_max, &mut counts).as_dvec3();
                    }
                }
                let want = (sum / f64::from(n * n)).as_vec3();
                assert_eq!(
                    img.get(x, y).to_array().map(f32::to_bits),
                    want.to_array().map(f32::to_bits),
                    "N = {n}, pixel ({x}, {y})"
                );
            }
        }
    }
}

#[test]
fn the_tile_size_follows_the_thread_count_and_the_pixels_do_not() {
    // 64×40 pixels are split into 8-pixel tiles for 1 or 2 threads and 4-pixel tiles for 4
    // (each thread gets at least 16 tiles while they can shrink); the image is the same.
    let scene = test_scene(Filter::Box, 64, 40);
    let accel = accel::build(AccelKind::Bvh, &scene.primitives).unwrap();
    let (one, _) = render(&scene, accel.as_ref(), &settings(3, 1, None)).unwrap();
    let (four, _) = render(&scene, accel.as_ref(), &settings(3, 4, None)).unwrap();
    assert!(
        one.pixels.iter().any(|p| p.x > 0.12),
        "the lit matte sphere must show"
    );
    assert_eq!(bits(&one), bits(&four), "1 vs 4 threads");
}
