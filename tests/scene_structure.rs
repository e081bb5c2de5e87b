//! Scene structure as Mitsuba reads it: `<path>` search order, `<include>` (merged scenes,
//! single objects, nesting, cycles, depth, errors inside), `<ref>`s, versions, the `ply`,
//! `serialized` and `cube` shapes, `shapegroup`/`instance`, and `--whitted`'s integrator
//! substitution.

mod common;

use std::path::Path;

use glam::{DMat3, DVec3, Vec2, Vec3};
use refray::scene::xml::{IntegratorPolicy, load_file, load_file_with, load_str, load_str_with};
use refray::scene::{Scene, SceneError, SceneErrorKind as Kind};
use refray::shape::Primitive;

/// A minimal valid scene around `body` (whose first line is line 6).
fn scene(body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <film type="hdrfilm"><rfilter type="box"/></film>
    </sensor>
{body}
</scene>
"#
    )
}

/// Writes `files` (name, text) into a fresh directory and loads `main.xml` from it.
fn load_files(
    test: &str,
    files: &[(&str, &str)],
) -> (std::path::PathBuf, Result<Scene, SceneError>) {
    let dir = common::scratch_dir(test);
    for (name, text) in files {
        let path = dir.join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    let result = load_file(&dir.join("main.xml"), &[]);
    (dir, result)
}

fn ok(r: Result<Scene, SceneError>) -> Scene {
    r.unwrap_or_else(|e| panic!("{e}"))
}

fn err(r: Result<Scene, SceneError>) -> SceneError {
    match r {
        Ok(_) => panic!("the scene loaded, but should not have"),
        Err(e) => e,
    }
}

/// An ASCII PLY with `n` triangles in a row along x (no normals).
fn strip_ply(n: usize) -> String {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {n}\nproperty list uchar int vertex_indices\nend_header\n",
        3 * n
    );
    for i in 0..n {
        let x = i as f32 * 2.0;
        s += &format!("{x} 0 0\n{} 0 0\n{x} 1 0\n", x + 1.0);
    }
    for i in 0..n {
        s += &format!("3 {} {} {}\n", 3 * i, 3 * i + 1, 3 * i + 2);
    }
    s
}

const PLY_SHAPE: &str = r#"<shape type="ply"><string name="filename" value="m.ply"/></shape>"#;

// ---------------------------------------------------------------------------------------------
// <path>

#[test]
fn later_paths_come_first_then_the_scene_directory() {
    let body = format!("<path value=\"a\"/>\n<path value=\"b\"/>\n{PLY_SHAPE}");
    let (_, r) = load_files(
        "path-order",
        &[
            ("main.xml", &scene(&body)),
            ("m.ply", &strip_ply(1)),
            ("a/m.ply", &strip_ply(2)),
            ("b/m.ply", &strip_ply(3)),
        ],
    );
    assert_eq!(ok(r).primitives.len(), 3, "the later <path> (b) wins");

    let body = format!("<path value=\"a\"/>\n{PLY_SHAPE}");
    let (_, r) = load_files(
        "path-over-scene-dir",
        &[
            ("main.xml", &scene(&body)),
            ("m.ply", &strip_ply(1)),
            ("a/m.ply", &strip_ply(2)),
        ],
    );
    assert_eq!(
        ok(r).primitives.len(),
        2,
        "a <path> comes before the scene's directory"
    );

    let (_, r) = load_files(
        "path-scene-dir",
        &[("main.xml", &scene(PLY_SHAPE)), ("m.ply", &strip_ply(1))],
    );
    assert_eq!(ok(r).primitives.len(), 1);
}

#[test]
fn a_path_after_the_shape_still_applies_to_it() {
    // Mitsuba resolves plugin files after parsing.
    let body = format!("{PLY_SHAPE}\n<path value=\"late\"/>");
    let (_, r) = load_files(
        "path-late",
        &[("main.xml", &scene(&body)), ("late/m.ply", &strip_ply(4))],
    );
    assert_eq!(ok(r).primitives.len(), 4);
}

#[test]
fn bad_paths_are_refused_where_they_are() {
    let (_, r) = load_files(
        "path-missing",
        &[("main.xml", &scene("<path value=\"nowhere\"/>"))],
    );
    let e = err(r);
    assert_eq!((e.kind, e.line), (Kind::Io, 6), "{e}");
    assert!(
        e.message.contains("nowhere") && e.message.contains("not found"),
        "{e}"
    );

    let (_, r) = load_files(
        "path-nested",
        &[(
            "main.xml",
            &scene("<shape type=\"sphere\"><path value=\".\"/></shape>"),
        )],
    );
    let e = err(r);
    assert_eq!((e.kind, e.line), (Kind::InvalidValue, 6), "{e}");
    assert!(e.message.contains("child of the root"), "{e}");

    let (_, r) = load_files("mesh-missing", &[("main.xml", &scene(PLY_SHAPE))]);
    let e = err(r);
    assert_eq!((e.kind, e.line), (Kind::Io, 6), "{e}");
    assert!(e.message.contains("not found: \"m.ply\""), "{e}");
}

// ---------------------------------------------------------------------------------------------
// <include>

#[test]
fn included_scenes_merge_and_single_objects_become_children() {
    let main = scene(
        r#"<include filename="sub/parts.xml"/>
<shape type="sphere"><include filename="sub/bsdf.xml"/></shape>"#,
    );
    let parts = r#"<scene version="2.1.0">
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.8, 0.1, 0.1"/></bsdf>
    <include filename="more.xml"/>
</scene>"#;
    // Relative to the file that includes it (sub/), not to the scene file.
    let more =
        r#"<scene version="3.0.0"><shape type="sphere" id="s2"><ref id="red"/></shape></scene>"#;
    let bsdf = r#"<bsdf type="conductor" version="3.0.0"/>"#;
    let (_, r) = load_files(
        "include-merge",
        &[
            ("main.xml", &main),
            ("sub/parts.xml", parts),
            ("sub/more.xml", more),
            ("sub/bsdf.xml", bsdf),
        ],
    );
    let s = ok(r);
    assert_eq!(s.shapes.len(), 2);
    assert_eq!(s.shapes[0].name, "s2");
    assert!(
        matches!(s.bsdf(0), refray::bsdf::Bsdf::Diffuse { .. }),
        "{:?}",
        s.bsdf(0)
    );
    assert!(
        matches!(s.bsdf(1), refray::bsdf::Bsdf::Conductor { .. }),
        "{:?}",
        s.bsdf(1)
    );
}

#[test]
fn an_error_inside_an_included_file_names_that_file_and_line() {
    let inc = "<scene version=\"3.0.0\">\n\n    <shape type=\"sphere\"><float name=\"radius\" value=\"-1\"/></shape>\n</scene>\n";
    let (dir, r) = load_files(
        "include-error",
        &[
            ("main.xml", &scene("<include filename=\"inc.xml\"/>")),
            ("inc.xml", inc),
        ],
    );
    let e = err(r);
    assert_eq!(e.file, dir.join("inc.xml").display().to_string(), "{e}");
    assert_eq!(e.line, 3, "{e}");
    assert!(e.message.contains("radius"), "{e}");

    // A parse-time error inside carries where the file was included.
    let inc = "<scene version=\"3.0.0\">\n<float name=\"x\" value=\"oops\"/>\n</scene>\n";
    let (_, r) = load_files(
        "include-parse-error",
        &[
            ("main.xml", &scene("<include filename=\"inc.xml\"/>")),
            ("inc.xml", inc),
        ],
    );
    let e = err(r);
    assert!(e.file.ends_with("inc.xml") && e.line == 2, "{e}");
    assert!(e.message.contains("main.xml:6"), "{e}");
}

#[test]
fn include_cycles_and_excessive_depth_are_refused_with_the_chain() {
    let a = "<scene version=\"3.0.0\"><include filename=\"b.xml\"/></scene>";
    let b = "<scene version=\"3.0.0\"><include filename=\"a.xml\"/></scene>";
    let (_, r) = load_files(
        "include-cycle",
        &[
            ("main.xml", &scene("<include filename=\"a.xml\"/>")),
            ("a.xml", a),
            ("b.xml", b),
        ],
    );
    let e = err(r);
    assert_eq!(e.kind, Kind::InvalidValue, "{e}");
    assert!(e.message.contains("include cycle"), "{e}");
    assert!(
        e.message.contains("a.xml → ") && e.message.contains("b.xml → "),
        "the chain is named: {e}"
    );

    // 14 nested files load (Mitsuba's limit: depth 15 fails); 15 do not.
    let chain = |n: usize| -> Vec<(String, String)> {
        let mut files = vec![(
            "main.xml".to_string(),
            scene("<include filename=\"f1.xml\"/>"),
        )];
        for i in 1..=n {
            let body = if i < n {
                format!("<include filename=\"f{}.xml\"/>", i + 1)
            } else {
                "<shape type=\"sphere\"/>".into()
            };
            files.push((
                format!("f{i}.xml"),
                format!("<scene version=\"3.0.0\">{body}</scene>"),
            ));
        }
        files
    };
    let as_refs = |f: &[(String, String)]| -> Vec<(String, String)> { f.to_vec() };
    let files = as_refs(&chain(14));
    let refs: Vec<(&str, &str)> = files
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let (_, r) = load_files("include-depth-ok", &refs);
    assert_eq!(ok(r).shapes.len(), 1);
    let files = chain(15);
    let refs: Vec<(&str, &str)> = files
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let (_, r) = load_files("include-depth-bad", &refs);
    let e = err(r);
    assert!(e.message.contains("nested deeper"), "{e}");
    assert!(
        e.message.contains("f14.xml → ") && e.message.contains("f15.xml"),
        "{e}"
    );
}

#[test]
fn include_mistakes_are_refused() {
    let (_, r) = load_files(
        "include-missing",
        &[("main.xml", &scene("<include filename=\"no.xml\"/>"))],
    );
    let e = err(r);
    assert_eq!((e.kind, e.line), (Kind::Io, 6), "{e}");
    assert!(e.message.contains("\"no.xml\" not found"), "{e}");

    let inc = "<scene><shape type=\"sphere\"/></scene>";
    let (_, r) = load_files(
        "include-no-version",
        &[
            ("main.xml", &scene("<include filename=\"inc.xml\"/>")),
            ("inc.xml", inc),
        ],
    );
    let e = err(r);
    assert_eq!(e.kind, Kind::Missing, "{e}");
    assert!(
        e.file.ends_with("inc.xml") && e.message.contains("version"),
        "{e}"
    );

    let inc = "<scene version=\"3.0.0\"><bsdf type=\"diffuse\" id=\"x\"/></scene>";
    let (_, r) = load_files(
        "include-duplicate-id",
        &[
            (
                "main.xml",
                &scene("<bsdf type=\"diffuse\" id=\"x\"/>\n<include filename=\"inc.xml\"/>"),
            ),
            ("inc.xml", inc),
        ],
    );
    let e = err(r);
    assert!(e.message.contains("duplicate id \"x\""), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Versions and references

/// Mitsuba 2 files load as they are; older ones are upgraded (tests/old_scenes.rs has the
/// rules), so a 0.6.0 file with camelCase names loads and a 3.0.0 one does not.
#[test]
fn mitsuba_2_files_load_and_older_ones_are_upgraded() {
    let text = scene("").replace("3.0.0", "2.2.1");
    assert!(load_str(&text, Path::new("."), "t.xml", &[]).is_ok());
    let camel = scene(
        r#"<shape type="sphere"><transform name="toWorld"><translate x="1"/></transform></shape>"#,
    );
    let text = camel.replace("3.0.0", "0.6.0");
    let s = load_str(&text, Path::new("."), "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.shapes.len(), 1);
    let e = load_str(&camel, Path::new("."), "t.xml", &[]).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::UnknownProperty, 6), "{e}");
    assert!(e.message.contains("unknown property \"toWorld\""), "{e}");
}

#[test]
fn forward_refs_reach_bsdfs_and_shapegroups() {
    let text = scene(
        r#"<shape type="instance"><ref id="g"/></shape>
<shape type="shapegroup" id="g"><shape type="sphere"><ref id="late"/></shape></shape>
<bsdf type="conductor" id="late"/>"#,
    );
    let s = load_str(&text, Path::new("."), "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.shapes.len(), 1);
    assert!(matches!(s.bsdf(0), refray::bsdf::Bsdf::Conductor { .. }));

    let text = scene(
        r#"<bsdf type="diffuse" id="b"/>
<shape type="instance"><ref id="b"/></shape>"#,
    );
    let e = load_str(&text, Path::new("."), "t.xml", &[]).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::InvalidValue, 7), "{e}");
    assert!(e.message.contains("shapegroup"), "{e}");

    let text = scene(r#"<shape type="instance"><ref id="nothing"/></shape>"#);
    let e = load_str(&text, Path::new("."), "t.xml", &[]).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::UnknownReference, 6), "{e}");
}

/// Mitsuba keeps scene-level films, samplers and filters for references: a sensor or film
/// may name them by id, in any order; anything else referenced there is refused.
#[test]
fn sensors_and_films_take_referenced_films_samplers_and_filters() {
    let text = r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective"><ref id="f"/><ref id="s"/></sensor>
    <sampler type="independent" id="s"><integer name="sample_count" value="9"/></sampler>
    <film type="hdrfilm" id="f">
        <integer name="width" value="40"/><integer name="height" value="30"/>
        <ref id="r"/>
    </film>
    <rfilter type="tent" id="r"/>
</scene>"#;
    let s = ok(load_str(text, Path::new("."), "t.xml", &[]));
    assert_eq!((s.camera.width, s.camera.height), (40, 30));
    assert_eq!(s.samples_per_axis, 3);
    assert_eq!(s.filter, refray::filter::Filter::new_tent(1.0));

    for (inner, line) in [
        (r#"<sensor type="perspective"><ref id="b"/></sensor>"#, 3),
        (
            r#"<sensor type="perspective"><film type="hdrfilm"><ref id="b"/></film></sensor>"#,
            3,
        ),
    ] {
        let text = format!(
            r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    {inner}
    <bsdf type="diffuse" id="b"/>
</scene>"#
        );
        let e = err(load_str(&text, Path::new("."), "t.xml", &[]));
        assert_eq!((e.kind, e.line), (Kind::UnknownProperty, line), "{e}");
        assert!(e.message.contains("unexpected <bsdf"), "{e}");
    }
    let text = r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective"><ref id="s"/><ref id="s"/></sensor>
    <sampler type="independent" id="s"/>
</scene>"#;
    let e = err(load_str(text, Path::new("."), "t.xml", &[]));
    assert!(e.message.contains("only one <sampler>"), "{e}");
}

/// `banner` and `compensate` are parameters Mitsuba 3's hdrfilm accepts and ignores.
#[test]
fn hdrfilm_ignores_banner_and_compensate_as_mitsuba_does() {
    let text = r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <film type="hdrfilm">
            <boolean name="banner" value="false"/><boolean name="compensate" value="true"/>
            <rfilter type="box"/>
        </film>
    </sensor>
</scene>"#;
    let s = ok(load_str(text, Path::new("."), "t.xml", &[]));
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("\"compensate\" is ignored")),
        "{:?}",
        s.notes
    );
    let e = err(load_str(
        &text.replace("compensate", "compensated"),
        Path::new("."),
        "t.xml",
        &[],
    ));
    assert_eq!(e.kind, Kind::UnknownProperty, "{e}");
}

// ---------------------------------------------------------------------------------------------
// Meshes

fn unit(v: Vec3) -> Vec3 {
    v.normalize()
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

fn triangles(s: &Scene) -> Vec<[Vec3; 3]> {
    s.primitives
        .iter()
        .map(|p| match p {
            Primitive::Triangle(t) => t.p,
            other => panic!("{other:?}"),
        })
        .collect()
}

/// A PLY of one triangle with normals, uv and a colour, in ASCII or binary little-endian.
fn one_triangle_ply(binary: bool) -> Vec<u8> {
    let header = |format: &str| {
        format!(
            "ply\nformat {format} 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\nproperty float u\nproperty float v\n\
             property float r\nproperty float g\nproperty float b\n\
             element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        )
    };
    let verts: [[f32; 11]; 3] = [
        [0.0, 0.0, 0.0, 0.0, 0.6, 0.8, 0.0, 0.0, 1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.6, 0.8, 1.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.6, 0.8, 0.0, 0.25, 0.0, 0.0, 1.0],
    ];
    if binary {
        let mut out = header("binary_little_endian").into_bytes();
        for v in verts {
            for x in v {
                out.extend(x.to_le_bytes());
            }
        }
        out.push(3);
        for i in [0i32, 1, 2] {
            out.extend(i.to_le_bytes());
        }
        out
    } else {
        let mut s = header("ascii");
        for v in verts {
            let t: Vec<String> = v.iter().map(|x| x.to_string()).collect();
            s += &(t.join(" ") + "\n");
        }
        s += "3 0 1 2\n";
        s.into_bytes()
    }
}

#[test]
fn ply_ascii_and_binary_give_the_same_world_mesh_with_transformed_normals() {
    let dir = common::scratch_dir("ply-formats");
    std::fs::write(dir.join("a.ply"), one_triangle_ply(false)).unwrap();
    std::fs::write(dir.join("b.ply"), one_triangle_ply(true)).unwrap();
    let shape = |f: &str, extra: &str| {
        format!(
            r#"<shape type="ply"><string name="filename" value="{f}"/>{extra}
    <transform name="to_world"><scale x="2" y="1" z="0.5"/><translate z="1"/></transform></shape>"#
        )
    };
    let reads_colour = r#"<bsdf type="diffuse"><texture type="mesh_attribute" name="reflectance"><string name="name" value="vertex_color"/></texture></bsdf>"#;
    let text = scene(&format!(
        "{}\n{}\n{}",
        shape("a.ply", reads_colour),
        shape("b.ply", r#"<boolean name="flip_tex_coords" value="true"/>"#),
        shape(
            "a.ply",
            r#"<boolean name="face_normals" value="true"/><boolean name="flip_normals" value="true"/>"#
        )
    ));
    let s = load_str(&text, &dir, "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    let t = triangles(&s);
    assert_eq!(t[0], t[1]);
    assert_eq!(
        t[0],
        [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(2.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0)
        ]
    );
    // Normals by the inverse transpose, renormalised: (0, 0.6, 0.8) → (0, 0.6, 1.6)/|…|.
    let m = DMat3::from_diagonal(DVec3::new(2.0, 1.0, 0.5));
    let expected = (m.inverse().transpose() * DVec3::new(0.0, 0.6, 0.8))
        .normalize()
        .as_vec3();
    for sh in &s.shapes[..2] {
        let n = sh.vertex_normals.as_ref().unwrap()[0];
        assert!(
            n.iter().all(|&c| close(c, expected, 1e-6)),
            "{n:?} vs {expected:?}"
        );
    }
    // uv as stored, or with v flipped; the colour, which the first shape's BSDF reads, kept
    // as an attribute per corner.
    assert_eq!(
        s.shapes[0].uv.per_vertex().unwrap()[0][2],
        Vec2::new(0.0, 0.25)
    );
    assert_eq!(
        s.shapes[1].uv.per_vertex().unwrap()[0][2],
        Vec2::new(0.0, 0.75)
    );
    let color = s.shapes[0]
        .attributes
        .iter()
        .find(|a| a.name == "vertex_color")
        .expect("vertex_color kept");
    assert_eq!(color.dim, 3);
    assert_eq!(color.values, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    // face_normals drops vertex normals; flip_normals is recorded.
    assert!(s.shapes[2].vertex_normals.is_none());
    assert!(s.shapes[2].flip_normals && !s.shapes[0].flip_normals);
}

#[test]
fn missing_normals_are_computed_angle_weighted_after_the_transform() {
    // Two faces at the origin: a right angle in the xy plane (normal +z) and a 45° wedge in
    // the xz plane (normal +y): the vertex normal weighs them 90 : 45.
    let dir = common::scratch_dir("ply-normals");
    std::fs::write(
        dir.join("m.ply"),
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\n\
         element face 2\nproperty list uchar uint vertex_index\nend_header\n\
         0 0 0\n1 0 0\n0 1 0\n1 0 1\n3 0 1 2\n3 0 3 1\n",
    )
    .unwrap();
    let text = scene(
        r#"<shape type="ply"><string name="filename" value="m.ply"/>
    <transform name="to_world"><rotate x="1" angle="90"/></transform></shape>"#,
    );
    let s = load_str(&text, &dir, "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    let n = s.shapes[0].vertex_normals.as_ref().unwrap()[0][0];
    // Rotated 90° about x: +z → −y, +y → +z.
    let expected = unit(Vec3::new(0.0, -2.0, 1.0));
    assert!(close(n, expected, 1e-6), "{n:?} vs {expected:?}");
}

#[test]
fn quads_in_a_ply_are_split_with_a_note_that_mitsuba_refuses_them() {
    let dir = common::scratch_dir("ply-quads");
    std::fs::write(
        dir.join("m.ply"),
        "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n\
         element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n",
    )
    .unwrap();
    let s = load_str(&scene(PLY_SHAPE), &dir, "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.primitives.len(), 2);
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("m.ply") && n.contains("Mitsuba 3.9.1 refuses")),
        "{:?}",
        s.notes
    );
}

#[test]
fn damaged_mesh_files_are_refused_at_the_filename() {
    let dir = common::scratch_dir("ply-bad");
    std::fs::write(
        dir.join("m.ply"),
        "ply\nformat ascii 1.0\nelement vertex 1\nend_header\n",
    )
    .unwrap();
    let e = load_str(&scene(PLY_SHAPE), &dir, "t.xml", &[]).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::Mesh, 6), "{e}");
    assert!(
        e.message.contains("m.ply") && e.message.contains("PLY"),
        "{e}"
    );
}

fn serialized_scene(extra: &str) -> String {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/meshes/two-shapes.serialized");
    scene(&format!(
        r#"<shape type="serialized"><string name="filename" value="{}"/>{extra}</shape>"#,
        file.display()
    ))
}

#[test]
fn serialized_shapes_are_chosen_by_index() {
    let load = |extra: &str| load_str(&serialized_scene(extra), Path::new("."), "t.xml", &[]);
    let s = load("").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.primitives.len(), 4, "shape 0: the tetrahedron");
    assert!(s.shapes[0].vertex_normals.is_some(), "computed normals");
    let s = load(r#"<integer name="shape_index" value="1"/>"#).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.primitives.len(), 8, "shape 1: the octahedron");
    // Its file normals are the unit vertex positions.
    let t = triangles(&s);
    let n = s.shapes[0].vertex_normals.as_ref().unwrap();
    assert!(close(n[0][0], t[0][0], 1e-6), "{:?} {:?}", n[0][0], t[0][0]);

    let e = load(r#"<integer name="shape_index" value="2"/>"#).unwrap_err();
    assert_eq!((e.kind, e.line), (Kind::Mesh, 6), "{e}");
    let e = load(r#"<integer name="shape_index" value="-1"/>"#).unwrap_err();
    assert_eq!(e.kind, Kind::InvalidValue, "{e}");
    let e = load(r#"<boolean name="flip_tex_coords" value="true"/>"#).unwrap_err();
    assert_eq!(
        e.kind,
        Kind::UnknownProperty,
        "Mitsuba's serialized has no flip_tex_coords: {e}"
    );
}

// ---------------------------------------------------------------------------------------------
// cube, shapegroup, instance

#[test]
fn the_cube_is_mitsubas_outward_24_vertex_mesh() {
    let text = scene(
        r#"<shape type="cube"><transform name="to_world"><scale x="2" y="1" z="1"/><translate x="5"/></transform></shape>"#,
    );
    let s = load_str(&text, Path::new("."), "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    let t = triangles(&s);
    assert_eq!(t.len(), 12);
    let centre = Vec3::new(5.0, 0.0, 0.0);
    let sh = &s.shapes[0];
    let normals = sh.vertex_normals.as_ref().unwrap();
    let uv = sh.uv.per_vertex().unwrap();
    for (k, tri) in t.iter().enumerate() {
        let n = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
        let mid = (tri[0] + tri[1] + tri[2]) / 3.0;
        assert!(n.dot(mid - centre) > 0.0, "triangle {k} faces inward");
        assert!(
            normals[k].iter().all(|&v| close(v, n, 1e-6)),
            "per-face normals"
        );
    }
    // Mitsuba's uv on the −Y face (the first two triangles): u = (z+1)/2, v = (x+1)/2 in
    // object space; object x = (world x − 5)/2.
    for k in 0..2 {
        for c in 0..3 {
            let p = t[k][c];
            let expected = Vec2::new((p.z + 1.0) / 2.0, ((p.x - 5.0) / 2.0 + 1.0) / 2.0);
            assert_eq!(uv[k][c], expected, "triangle {k} corner {c}");
        }
    }
}

#[test]
fn instances_place_every_member_and_mirrors_keep_normals_outward() {
    let text = scene(
        r#"<shape type="shapegroup" id="g">
    <shape type="cube" id="c"/>
    <shape type="sphere" id="s"><point name="center" x="0" y="3" z="0"/></shape>
</shape>
<shape type="instance" id="plain"><ref id="g"/></shape>
<shape type="instance" id="mirror"><ref id="g"/>
    <transform name="to_world"><scale x="-1"/><translate x="10"/></transform></shape>"#,
    );
    let s = load_str(&text, Path::new("."), "t.xml", &[]).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = s.shapes.iter().map(|sh| sh.name.as_str()).collect();
    assert_eq!(names, ["c@plain", "s@plain", "c@mirror", "s@mirror"]);
    assert_eq!(s.primitives.len(), 2 * 13);
    // The mirrored cube still has outward winding normals, the mirrored sphere is not flipped.
    let centre = Vec3::new(10.0, 0.0, 0.0);
    for p in &s.primitives[13..25] {
        let Primitive::Triangle(t) = p else { panic!() };
        let n = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
        assert!(n.dot((t.p[0] + t.p[1] + t.p[2]) / 3.0 - centre) > 0.0);
    }
    assert!(!s.shapes[3].flip_normals);
    let Primitive::Sphere(sp) = s.primitives[25] else {
        panic!()
    };
    assert_eq!(sp.center, Vec3::new(10.0, 3.0, 0.0));
}

#[test]
fn instancing_mistakes_are_refused() {
    let cases = [
        (
            r#"<shape type="shapegroup" id="g"><shape type="shapegroup"/></shape>"#,
            "cannot hold a shapegroup",
        ),
        (r#"<shape type="instance"/>"#, "exactly one shapegroup"),
        (
            r#"<shape type="shapegroup" id="g"><bsdf type="diffuse"/></shape>"#,
            "shapes only",
        ),
    ];
    for (body, needle) in cases {
        let e = load_str(&scene(body), Path::new("."), "t.xml", &[]).unwrap_err();
        assert_eq!(e.line, 6, "{e}");
        assert!(e.message.contains(needle), "{needle:?}: {e}");
    }
}

// ---------------------------------------------------------------------------------------------
// --whitted

fn integrator_scene(integrator: &str) -> String {
    scene("").replace("<integrator type=\"whitted\"/>", integrator)
}

fn substitute(integrator: &str) -> Result<(Scene, String, u32), SceneError> {
    let (s, sub) = load_str_with(
        &integrator_scene(integrator),
        Path::new("."),
        "t.xml",
        &[],
        IntegratorPolicy::SubstituteWhitted,
    )?;
    let sub = sub.expect("a substitution is recorded");
    Ok((s, sub.replaced, sub.max_depth))
}

#[test]
fn whitted_substitution_maps_mitsuba_depth_to_specular_bounces() {
    let (s, replaced, d) =
        substitute(r#"<integrator type="path"><integer name="max_depth" value="8"/></integrator>"#)
            .unwrap();
    assert_eq!((replaced.as_str(), d, s.max_depth), ("path", 6, 6));
    let (_, _, d) = substitute(
        r#"<integrator type="volpath"><integer name="max_depth" value="-1"/><integer name="rr_depth" value="5"/></integrator>"#,
    )
    .unwrap();
    assert_eq!(d, 5, "unbounded becomes refray's default");
    let (_, replaced, d) = substitute("").unwrap();
    assert!(
        replaced.starts_with("none (the scene has no integrator"),
        "{replaced}"
    );
    assert_eq!(d, 5);
    let (_, replaced, d) = substitute(
        r#"<integrator type="moment"><integrator type="path"><integer name="max_depth" value="3"/></integrator></integrator>"#,
    )
    .unwrap();
    assert_eq!((replaced.as_str(), d), ("moment > path", 1));
    let (_, _, d) = substitute(r#"<integrator type="direct"/>"#).unwrap();
    assert_eq!(d, 0);
    let e =
        substitute(r#"<integrator type="aov"><string name="aovs" value="d:depth"/></integrator>"#)
            .unwrap_err();
    assert_eq!(e.kind, Kind::Unsupported, "{e}");
    // The scene's own whitted is not substituted.
    let (_, sub) = load_str_with(
        &scene(""),
        Path::new("."),
        "t.xml",
        &[],
        IntegratorPolicy::SubstituteWhitted,
    )
    .unwrap();
    assert!(sub.is_none());
}

/// A stand-in for Mitsuba's integrator says when the scene's environment would have lit
/// surfaces there: refray's lights none, so the image differs by design.
#[test]
fn whitted_substitution_records_that_the_environment_lights_nothing() {
    for (emitter, said) in [
        (r#"<emitter type="constant"/>"#, true),
        (r#"<emitter type="point"/>"#, false),
    ] {
        let text = integrator_scene(r#"<integrator type="path"/>"#)
            .replace("</scene>", &format!("{emitter}\n</scene>"));
        let (_, sub) = load_str_with(
            &text,
            Path::new("."),
            "t.xml",
            &[],
            IntegratorPolicy::SubstituteWhitted,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let why = sub.expect("a substitution is recorded").explanation;
        assert_eq!(
            why.contains(r#"the <emitter type="constant"> at t.xml:7 is a background only"#),
            said,
            "{why}"
        );
    }
}

#[test]
fn without_the_flag_other_integrators_are_refused_naming_it() {
    for integrator in [r#"<integrator type="path"/>"#, ""] {
        let e = load_str(&integrator_scene(integrator), Path::new("."), "t.xml", &[]).unwrap_err();
        assert!(e.message.contains("--whitted"), "{e}");
    }
    // load_file_with is the same path from a file.
    let dir = common::scratch_dir("whitted-file");
    std::fs::write(
        dir.join("s.xml"),
        integrator_scene(r#"<integrator type="prb"/>"#),
    )
    .unwrap();
    let (_, sub) =
        load_file_with(&dir.join("s.xml"), &[], IntegratorPolicy::SubstituteWhitted).unwrap();
    let sub = sub.unwrap();
    assert!(sub.at.ends_with("s.xml:2"), "{}", sub.at);
}

#[test]
fn render_whitted_records_the_substitution_in_the_sidecar_and_on_stderr() {
    let dir = common::scratch_dir("whitted-cli");
    let text = integrator_scene(
        r#"<integrator type="path"><integer name="max_depth" value="4"/></integrator>"#,
    )
    .replace(
        "<film type=\"hdrfilm\">",
        "<film type=\"hdrfilm\"><integer name=\"width\" value=\"8\"/><integer name=\"height\" value=\"6\"/>",
    );
    std::fs::write(dir.join("s.xml"), text).unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["render", "s.xml", "-q", "-o", "out.exr"];
        args.extend_from_slice(extra);
        std::process::Command::new(env!("CARGO_BIN_EXE_refray"))
            .args(&args)
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let refused = run(&[]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--whitted"));
    assert!(!dir.join("out.exr").exists());

    let done = run(&["--whitted"]);
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{stderr}");
    assert!(
        stderr.contains("integrator path at s.xml:2 replaced by whitted with max_depth 2"),
        "{stderr}"
    );
    let sidecar: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("out.json")).unwrap()).unwrap();
    let sub = &sidecar["integrator_substitution"];
    assert_eq!(sub["replaced"], "path");
    assert_eq!(sub["given_max_depth"], 4);
    assert_eq!(sub["max_depth"], 2);
    assert_eq!(sidecar["settings"]["max_depth"], 2);
}

/// The loader returns every file it read, the scene file first and then in the order each was
/// first found, each once, however it was found: nested includes, a mesh through `<path>`
/// (read once, for the anchor's bounds and for the shape, and placed by five instances).
#[test]
fn the_loader_lists_every_file_it_read() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let loaded = refray::scene::xml::load_file_anchored(
        &dir.join("instances.xml"),
        &[],
        IntegratorPolicy::RequireWhitted,
        refray::scene::xml::AnchorPolicy::Auto,
    )
    .unwrap();
    let names: Vec<String> = loaded
        .inputs
        .iter()
        .map(|p| {
            p.canonicalize()
                .unwrap()
                .strip_prefix(dir.canonicalize().unwrap())
                .unwrap()
                .display()
                .to_string()
        })
        .collect();
    assert_eq!(
        names,
        [
            "instances.xml",
            "include/instance-materials.xml",
            "include/floor.xml",
            "include/mirror-bsdf.xml",
            "meshes/blob.ply",
        ]
    );
}
