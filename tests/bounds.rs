//! Sizes bounded before they are allocated, and work bounded in the loader. A small file that
//! declares, inflates to or is multiplied into something huge is refused from what it declares,
//! with an error naming the file, the size and the limit, before the memory is spent; loading
//! stays linear in what it reads. Every hostile file is generated here and is small on disk.
//!
//! Runs that could allocate go through the command line under an address-space limit
//! (`ulimit -v`), so that an allocation the checks should have prevented fails the run (an
//! abort, not the refusal's exit code 2) rather than passing slowly; the loader's work is
//! bounded by what it counts ([`refray::scene::LoadTally`]), not by timing.

mod common;

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use common::scratch_dir;
use flate2::{Compress, Compression, FlushCompress, Status};
use refray::limits;
use refray::scene::xml;

/// The address space a refused run gets: the loader's own needs are far below it, every
/// allocation the checks prevent far above.
const CAP_MIB: u64 = 1024;

/// A scene: a 4×4 film at 1 spp looking down −z, a point light, and `body`.
fn scene(body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" value="0, 3, 3"/><rgb name="intensity" value="10"/></emitter>
{body}
</scene>
"#
    )
}

/// Writes `text` as `scene.xml` in `dir` and renders it with `extra` arguments under an
/// address-space limit of `cap_mib` MiB; returns the exit code (`None` if killed by a signal)
/// and stderr.
fn render_capped(dir: &Path, text: &str, cap_mib: u64, extra: &[&str]) -> (Option<i32>, String) {
    std::fs::write(dir.join("scene.xml"), text).unwrap();
    let run = Command::new("sh")
        .arg("-c")
        .arg(r#"ulimit -v "$1" && shift && exec "$@""#)
        .arg("sh")
        .arg((cap_mib * 1024).to_string())
        .arg(env!("CARGO_BIN_EXE_refray"))
        .args(["render", "scene.xml", "-q", "-o", "out.exr"])
        .args(extra)
        .current_dir(dir)
        .output()
        .expect("run refray");
    (
        run.status.code(),
        String::from_utf8_lossy(&run.stderr).into_owned(),
    )
}

/// Asserts a refusal: exit code 2 (an abort on a failed allocation gives none, or 134), with
/// every one of `needles` in the message.
fn assert_refused((code, stderr): &(Option<i32>, String), needles: &[&str]) {
    assert_eq!(*code, Some(2), "stderr: {stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    }
}

fn assert_renders((code, stderr): &(Option<i32>, String)) {
    assert_eq!(*code, Some(0), "stderr: {stderr}");
}

// ---------------------------------------------------------------------------------------------
// Generators

/// Deflates `input` into `out` with `flush`, all of it.
fn deflate(c: &mut Compress, mut input: &[u8], flush: FlushCompress, out: &mut Vec<u8>) {
    loop {
        out.reserve(64 << 10);
        let before = c.total_in();
        let status = c.compress_vec(input, out, flush).unwrap();
        input = &input[(c.total_in() - before) as usize..];
        if input.is_empty() && (status == Status::StreamEnd || out.len() < out.capacity()) {
            return;
        }
    }
}

/// A Mitsuba serialized file (version 4) of one shape with `vertices` vertices and `triangles`
/// triangles, all zero (every triangle is vertex 0 three times), a valid zlib stream. The
/// zeros are deflated one MiB at a time after a full flush, and that MiB's bytes are repeated:
/// a file of about 1 KB per MiB it inflates to, the ratio DEFLATE allows at most.
fn serialized(vertices: u64, triangles: u64) -> Vec<u8> {
    const MIB: u64 = 1 << 20;
    const ADLER: u64 = 65_521;
    let mut c = Compress::new(Compression::best(), false);
    let mut z = vec![0x78, 0xda];
    let mut header = 0u32.to_le_bytes().to_vec(); // flags: f32 positions only
    header.push(0); // the shape's name, empty
    header.extend_from_slice(&vertices.to_le_bytes());
    header.extend_from_slice(&triangles.to_le_bytes());
    deflate(&mut c, &header, FlushCompress::Full, &mut z);
    let zeros = 12 * (vertices + triangles);
    // Adler-32 of the header, then of the zeros: each adds nothing to `a` and `a` to `b`.
    let (mut a, mut b) = (1u64, 0u64);
    for &byte in &header {
        a = (a + u64::from(byte)) % ADLER;
        b = (b + a) % ADLER;
    }
    b = (b + zeros % ADLER * a) % ADLER;
    let chunk = vec![0u8; MIB as usize];
    if zeros >= MIB {
        deflate(&mut c, &chunk, FlushCompress::Full, &mut z);
        let mut one = Vec::new();
        deflate(&mut c, &chunk, FlushCompress::Full, &mut one);
        for _ in 1..zeros / MIB {
            z.extend_from_slice(&one);
        }
    }
    deflate(
        &mut c,
        &chunk[..(zeros % MIB) as usize],
        FlushCompress::Finish,
        &mut z,
    );
    z.extend_from_slice(&((b << 16 | a) as u32).to_be_bytes());
    let mut file = vec![0x1c, 0x04, 4, 0];
    file.extend_from_slice(&z);
    file.extend_from_slice(&0u64.to_le_bytes()); // shape 0 starts at byte 0
    file.extend_from_slice(&1u32.to_le_bytes());
    file
}

/// One part of an OpenEXR header: a scanline image of `width`×`height` texels whose channels
/// are 32-bit floats, ZIP-compressed.
struct Part {
    width: u32,
    height: u32,
    channels: &'static [&'static str],
}

/// An OpenEXR file of `parts` (a multipart file if more than one) whose headers say what they
/// say and whose pixel data is zeros, padded to `len` bytes: what a reader must refuse from the
/// headers alone.
fn exr(parts: &[Part], len: usize) -> Vec<u8> {
    fn attr(out: &mut Vec<u8>, name: &str, ty: &str, value: &[u8]) {
        for s in [name, ty] {
            out.extend_from_slice(s.as_bytes());
            out.push(0);
        }
        out.extend_from_slice(&(value.len() as i32).to_le_bytes());
        out.extend_from_slice(value);
    }
    let ints = |v: &[i32]| v.iter().flat_map(|i| i.to_le_bytes()).collect::<Vec<u8>>();
    let multi = parts.len() > 1;
    let mut out = vec![0x76, 0x2f, 0x31, 0x01];
    out.extend_from_slice(&(2u32 | if multi { 0x1000 } else { 0 }).to_le_bytes());
    let chunks = |p: &Part| p.height.div_ceil(16);
    for (i, p) in parts.iter().enumerate() {
        let mut channels = Vec::new();
        let mut names = p.channels.to_vec();
        names.sort_unstable();
        for c in names {
            channels.extend_from_slice(c.as_bytes());
            channels.push(0);
            channels.extend_from_slice(&ints(&[2, 0, 1, 1])); // float, pLinear 0 + 3 reserved
        }
        channels.push(0);
        let (w, h) = (p.width as i32, p.height as i32);
        attr(&mut out, "channels", "chlist", &channels);
        attr(&mut out, "compression", "compression", &[3]); // ZIP
        attr(
            &mut out,
            "dataWindow",
            "box2i",
            &ints(&[0, 0, w - 1, h - 1]),
        );
        attr(
            &mut out,
            "displayWindow",
            "box2i",
            &ints(&[0, 0, w - 1, h - 1]),
        );
        attr(&mut out, "lineOrder", "lineOrder", &[0]);
        attr(&mut out, "pixelAspectRatio", "float", &1f32.to_le_bytes());
        attr(&mut out, "screenWindowCenter", "v2f", &[0; 8]);
        attr(&mut out, "screenWindowWidth", "float", &1f32.to_le_bytes());
        if multi {
            attr(&mut out, "name", "string", format!("part{i}").as_bytes());
            attr(&mut out, "type", "string", b"scanlineimage");
            attr(&mut out, "chunkCount", "int", &ints(&[chunks(p) as i32]));
        }
        out.push(0);
    }
    if multi {
        out.push(0);
    }
    for p in parts {
        out.extend(std::iter::repeat_n(0u8, 8 * chunks(p) as usize));
    }
    assert!(
        out.len() <= len,
        "the headers alone are {} bytes",
        out.len()
    );
    out.resize(len, 0);
    out
}

/// A `size`² RGB PNG.
fn png(path: &Path, size: u32) {
    image::RgbImage::from_pixel(size, size, image::Rgb([128, 64, 32]))
        .save(path)
        .unwrap();
}

/// A binary PLY of a fan of `faces` triangles over `vertices` vertices on a circle, each
/// vertex carrying `unused` float attributes `aI_x aI_y aI_z` (`3 · unused` floats) no texture
/// reads.
fn ply_with_attributes(vertices: u32, faces: u32, unused: u32) -> Vec<u8> {
    let mut head = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {vertices}\n\
         property float x\nproperty float y\nproperty float z\n"
    );
    for i in 0..unused {
        for axis in ["x", "y", "z"] {
            writeln!(head, "property float a{i}_{axis}").unwrap();
        }
    }
    write!(
        head,
        "element face {faces}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .unwrap();
    let mut out = head.into_bytes();
    for v in 0..vertices {
        let angle = v as f32 / vertices as f32 * std::f32::consts::TAU;
        for x in [angle.cos(), angle.sin(), 0.0] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        for k in 0..3 * unused {
            out.extend_from_slice(&(k as f32).to_le_bytes());
        }
    }
    for f in 0..faces {
        out.push(3);
        let a = 1 + f % (vertices - 2);
        for i in [0, a, a + 1] {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    out
}

fn serialized_shape(file: &str) -> String {
    format!(
        r#"<shape type="serialized"><string name="filename" value="{file}"/><bsdf type="diffuse"/></shape>"#
    )
}

// 1. Sizes declared, inflated or multiplied ---------------------------------------------------

/// A serialized zlib stream inflating to 4·10⁷ triangles (a 470 KB file, 480 MB inflated, 10 GB
/// flattened) or 6·10⁷ vertices was inflated and flattened: the count check allowed 1100 times
/// the compressed size. The counts in the shape's header are now checked against the primitive
/// limit and the inflated-size limit before anything is inflated.
#[test]
fn serialized_bombs_are_refused_from_their_counts() {
    let dir = scratch_dir("serialized-bombs");
    for (name, vertices, triangles, needle) in [
        (
            "triangles.serialized",
            3,
            40_000_000,
            "40000000 triangles, more than the limit of 16777216",
        ),
        (
            "vertices.serialized",
            60_000_000,
            1,
            "60000000 vertices, more than the limit of 16777216",
        ),
    ] {
        let file = serialized(vertices, triangles);
        assert!(file.len() < 1 << 20, "{name}: {} bytes", file.len());
        std::fs::write(dir.join(name), &file).unwrap();
        let run = render_capped(&dir, &scene(&serialized_shape(name)), CAP_MIB, &[]);
        assert_refused(&run, &[name, "scene.xml:", needle, "--max-primitives"]);
    }
    // A shape of the same kind within the limit loads; under a lowered limit it is refused.
    std::fs::write(dir.join("small.serialized"), serialized(3, 5000)).unwrap();
    let text = scene(&serialized_shape("small.serialized"));
    assert_renders(&render_capped(&dir, &text, CAP_MIB, &[]));
    assert_refused(
        &render_capped(&dir, &text, CAP_MIB, &["--max-primitives", "4999"]),
        &["5000 triangles, more than the limit of 4999"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A 97 KB mesh placed by 5000 instances flattened to 10⁸ triangles with no limit, and so did
/// the same mesh named by 5000 shapes. The scene's primitives are counted before any shape is
/// built, and the element that passes the limit is named.
#[test]
fn instancing_past_the_primitive_limit_is_refused_before_flattening() {
    let dir = scratch_dir("instances");
    std::fs::write(dir.join("mesh.serialized"), serialized(3, 20_000)).unwrap();
    let group = format!(
        r#"<shape type="shapegroup" id="g">{}</shape>"#,
        serialized_shape("mesh.serialized")
    );
    let instances = |n: usize| {
        let mut body = group.clone();
        for i in 0..n {
            write!(
                body,
                "\n<shape type=\"instance\"><ref id=\"g\"/><transform name=\"to_world\"><translate x=\"{i}\"/></transform></shape>"
            )
            .unwrap();
        }
        scene(&body)
    };
    // 839 × 20 000 is the first count past 2²⁴; the 839th instance is on line 9 + 839.
    assert_refused(
        &render_capped(&dir, &instances(5000), CAP_MIB, &[]),
        &[
            "scene.xml:848:",
            "16780000 primitives (this instance of shapegroup \"g\" adds 20000)",
            "more than the limit of 16777216",
            "--max-primitives",
        ],
    );
    let shapes: String = (0..5000)
        .map(|_| serialized_shape("mesh.serialized"))
        .collect::<Vec<_>>()
        .join("\n");
    assert_refused(
        &render_capped(&dir, &scene(&shapes), CAP_MIB, &[]),
        &[
            "scene.xml:847:",
            "this shape of mesh.serialized adds 20000",
            "more than the limit of 16777216",
        ],
    );
    // Within a raised or lowered limit, the same scene renders or is refused.
    let four = instances(4);
    assert_renders(&render_capped(&dir, &four, CAP_MIB, &[]));
    assert_renders(&render_capped(
        &dir,
        &four,
        CAP_MIB,
        &["--max-primitives", "80000"],
    ));
    assert_refused(
        &render_capped(&dir, &four, CAP_MIB, &["--max-primitives", "79999"]),
        &["80000 primitives", "limit of 79999"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A PLY whose 100 three-component attributes (300 floats a vertex) no texture reads were copied
/// to every corner of its 400 000 triangles: 1.4 GB for nothing. They are not kept now; one that
/// a texture reads is, and a shape whose BSDF reads more attributes than the limit is refused.
#[test]
fn mesh_attributes_no_texture_reads_are_not_kept() {
    let dir = scratch_dir("ply-attributes");
    std::fs::write(
        dir.join("mesh.ply"),
        ply_with_attributes(1000, 400_000, 100),
    )
    .unwrap();
    let shape = |bsdf: &str| {
        format!(r#"<shape type="ply"><string name="filename" value="mesh.ply"/>{bsdf}</shape>"#)
    };
    let attribute = |name: &str| {
        format!(
            r#"<texture type="mesh_attribute" name="reflectance"><string name="name" value="{name}"/></texture>"#
        )
    };
    let plain = scene(&shape(r#"<bsdf type="diffuse"/>"#));
    assert_renders(&render_capped(&dir, &plain, CAP_MIB, &[]));
    let read = scene(&shape(&format!(
        r#"<bsdf type="diffuse">{}</bsdf>"#,
        attribute("vertex_a7")
    )));
    assert_renders(&render_capped(&dir, &read, CAP_MIB, &[]));
    let s = xml::load_file(&dir.join("scene.xml"), &[]).unwrap();
    let kept: Vec<&str> = s.shapes[0]
        .attributes
        .iter()
        .map(|a| a.name.as_str())
        .collect();
    assert_eq!(kept, ["vertex_a7"]);
    // Five attributes through a blend of blends: past the limit of four per shape.
    let leaf = |name: &str| {
        format!(
            r#"<bsdf type="conductor"><texture type="mesh_attribute" name="specular_reflectance"><string name="name" value="{name}"/></texture></bsdf>"#
        )
    };
    let blend = |a: &str, b: &str, w: &str| {
        format!(
            r#"<bsdf type="blendbsdf"><texture type="mesh_attribute" name="weight"><string name="name" value="{w}"/></texture>{a}{b}</bsdf>"#
        )
    };
    let five = blend(
        &blend(&leaf("vertex_a1"), &leaf("vertex_a2"), "vertex_a3"),
        &leaf("vertex_a4"),
        "vertex_a5",
    );
    let run = render_capped(&dir, &scene(&shape(&five)), CAP_MIB, &[]);
    assert_refused(&run, &["scene.xml:", "more than 4 mesh attributes"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The envmap reader had no size check: a 480 KB header claiming 60000² texels was a 43 GB
/// allocation, while the texture reader refused the same file. Both now go through the one
/// check, from the header, and refuse the same files: a side past the limit, more texels than
/// an image may hold, and more pixel data than the file can hold.
#[test]
fn envmaps_and_bitmaps_refuse_the_same_oversized_headers() {
    let dir = scratch_dir("exr-headers");
    let rgb = &["R", "G", "B"][..];
    let one = |w, h| Part {
        width: w,
        height: h,
        channels: rgb,
    };
    let cases = [
        (
            "side.exr",
            one(60_000, 60_000),
            "60000×60000 texels",
            "32768",
        ),
        (
            "texels.exr",
            one(6000, 6000),
            "6000×6000 texels",
            "33554432 texels in all (--max-texels",
        ),
        ("lying.exr", one(30_000, 30_000), "30000×30000", "can hold"),
    ];
    for (name, part, size, limit) in cases {
        std::fs::write(dir.join(name), exr(&[part], 480_000)).unwrap();
        let envmap =
            format!(r#"<emitter type="envmap"><string name="filename" value="{name}"/></emitter>"#);
        let bitmap = format!(
            r#"<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{name}"/></texture></bsdf></shape>"#
        );
        for body in [envmap, bitmap] {
            let run = render_capped(&dir, &scene(&body), CAP_MIB, &[]);
            assert_refused(&run, &[name, "scene.xml:", size, limit]);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A multipart EXR whose first part is 1×1 (luminance) passed the check, which looked at that
/// part only, and its 30000² RGB second part was read: 10.8 GB. Every part is checked before
/// anything is read, and the texels of all parts count.
#[test]
fn every_part_of_a_multipart_exr_is_checked_before_reading() {
    let dir = scratch_dir("exr-multipart");
    let small = Part {
        width: 1,
        height: 1,
        channels: &["Y"],
    };
    let big = |side| Part {
        width: side,
        height: side,
        channels: &["R", "G", "B"],
    };
    let cases = [
        (
            exr(&[small, big(30_000)], 480_000),
            "part 1 of 2",
            "can hold",
        ),
        (
            exr(
                &[
                    Part {
                        width: 1,
                        height: 1,
                        channels: &["Y"],
                    },
                    big(6000),
                ],
                480_000,
            ),
            "36000001 texels in all its parts",
            "at most 32768 texels a side and 33554432 texels in all",
        ),
    ];
    for (file, what, limit) in cases {
        std::fs::write(dir.join("multi.exr"), file).unwrap();
        for body in [
            r#"<emitter type="envmap"><string name="filename" value="multi.exr"/></emitter>"#,
            r#"<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="multi.exr"/></texture></bsdf></shape>"#,
        ] {
            let run = render_capped(&dir, &scene(body), CAP_MIB, &[]);
            assert_refused(&run, &["multi.exr", what, limit]);
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Images are bounded together too: each bitmap and the envmap claim their texels, from their
/// headers, from the scene's budget (lowered here to make it small), and the one that passes it
/// is named. Within the default limits the same scene renders.
#[test]
fn the_scene_s_images_are_bounded_in_total() {
    let dir = scratch_dir("texels-total");
    let mut body = String::new();
    for i in 0..5 {
        png(&dir.join(format!("t{i}.png")), 64);
        write!(
            body,
            r#"<shape type="sphere"><point name="center" x="{i}" y="0" z="0"/><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="t{i}.png"/></texture></bsdf></shape>"#
        )
        .unwrap();
    }
    let text = scene(&body);
    assert_renders(&render_capped(&dir, &text, CAP_MIB, &[]));
    // 4 × 4096 texels fit in 16 384; the fifth image does not.
    assert_refused(
        &render_capped(&dir, &text, CAP_MIB, &["--max-scene-texels", "16384"]),
        &[
            "t4.png is 64×64 texels",
            "20480 texels, more than the limit of 16384",
        ],
    );
    assert_refused(
        &render_capped(&dir, &text, CAP_MIB, &["--max-texels", "4095"]),
        &["t0.png is 64×64 texels", "4095 texels in all"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A bitmap naming `/dev/zero` was read up to the 4 GiB mesh-file limit. A device is now
/// refused as what it is before anything opens it, and an image file is read up to 16 bytes for
/// each texel an image may hold (an uncompressed float RGBA EXR), plus 1 MiB: a longer file is
/// refused by its length.
#[test]
fn a_bitmap_from_an_endless_device_or_too_long_a_file_is_refused() {
    let dir = scratch_dir("texture-dev-zero");
    let body = |file: &str| {
        format!(
            r#"<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{file}"/></texture></bsdf></shape>"#
        )
    };
    let bytes = limits::max_image_file_bytes(limits::DEFAULT_MAX_TEXELS);
    assert_eq!(bytes >> 20, 513);
    let run = render_capped(&dir, &scene(&body("/dev/zero")), CAP_MIB, &[]);
    assert_refused(&run, &["/dev/zero", "is a character device, not a file"]);
    std::fs::write(dir.join("long.png"), vec![0u8; 3 << 20]).unwrap();
    let run = render_capped(
        &dir,
        &scene(&body("long.png")),
        CAP_MIB,
        &["--max-texels", "1000"],
    );
    assert_refused(&run, &["long.png", "at most 1 MiB"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

// 2. Work in the loader -----------------------------------------------------------------------

/// A file named by many shapes or textures was read (and an OBJ parsed) once for each, and a
/// serialized file once for each shape index: a large file named often multiplied the work
/// without multiplying its limits. Each is read once now.
#[test]
fn a_file_named_many_times_is_read_once() {
    let dir = scratch_dir("read-once");
    std::fs::write(dir.join("mesh.serialized"), serialized(3, 10)).unwrap();
    std::fs::write(dir.join("tri.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    png(&dir.join("tex.png"), 8);
    let mut body = String::new();
    for i in 0..100 {
        write!(
            body,
            r#"{}
<shape type="obj"><string name="filename" value="tri.obj"/><transform name="to_world"><translate x="{i}"/></transform></shape>
<shape type="sphere"><bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="tex.png"/></texture></bsdf></shape>
"#,
            serialized_shape("mesh.serialized")
        )
        .unwrap();
    }
    std::fs::write(dir.join("scene.xml"), scene(&body)).unwrap();
    let s = xml::load_file(&dir.join("scene.xml"), &[]).unwrap();
    assert_eq!(s.shapes.len(), 300);
    assert_eq!(s.loaded.files_read, 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `depth` files, each including the next one ten times, the last empty, and a scene including
/// the first: 10 + 100 + … + 10^depth includes.
fn include_tree(dir: &Path, depth: usize) -> PathBuf {
    for level in 1..=depth {
        let mut text = String::from("<scene version=\"3.0.0\">\n");
        if level < depth {
            for _ in 0..10 {
                writeln!(text, "<include filename=\"inc{}.xml\"/>", level + 1).unwrap();
            }
        }
        text.push_str("</scene>\n");
        std::fs::write(dir.join(format!("inc{level}.xml")), text).unwrap();
    }
    let path = dir.join("scene.xml");
    let mut body = String::new();
    for _ in 0..10 {
        body.push_str("<include filename=\"inc1.xml\"/>\n");
    }
    std::fs::write(&path, scene(&body)).unwrap();
    path
}

/// Fourteen small files each including the next ten times were 10¹⁴ parses. The includes of one
/// load are counted, each time a file is included, and the one past the limit is refused with
/// its file and line; so are included files that would take the scene text past its limit,
/// before they are read.
#[test]
fn includes_are_bounded_over_the_whole_load() {
    let dir = scratch_dir("include-tree");
    // 111 110 includes (the old loader read them all), then the 10¹⁴ of depth 14.
    for depth in [5, 14] {
        let path = include_tree(&dir, depth);
        let e = xml::load_file(&path, &[]).unwrap_err().to_string();
        assert!(
            e.contains("include number 10001")
                && e.contains("at most 10000 includes")
                && e.contains(".xml:"),
            "{e}"
        );
    }
    // Ten includes are counted as ten.
    let path = include_tree(&dir, 1);
    let s = xml::load_file(&path, &[]).unwrap();
    assert_eq!(s.loaded.includes, 10);
    // A file that fits the limit alone but not after what was read before it: refused by its
    // length, before it is read (it is a sparse file of zeros, which would not parse).
    let big = std::fs::File::create(dir.join("big.xml")).unwrap();
    big.set_len(limits::MAX_SCENE_TEXT_BYTES - 100).unwrap();
    let text = scene(r#"<include filename="inc1.xml"/><include filename="big.xml"/>"#);
    let mut f = std::fs::File::create(&path).unwrap();
    f.write_all(text.as_bytes()).unwrap();
    let e = xml::load_file(&path, &[]).unwrap_err().to_string();
    assert!(
        e.contains("scene.xml:9:")
            && e.contains("big.xml")
            && e.contains("more than the limit of 268435456 bytes"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// 3000 `<path>`s of one directory made each of 3000 mesh names a search of 3000 directories
/// (26 s of file-system calls); a directory listed again is moved to the front, a name is
/// resolved once per search list, and the list holds at most 256 directories.
#[test]
fn search_paths_are_bounded_and_each_name_resolved_once() {
    let dir = scratch_dir("search-paths");
    std::fs::write(dir.join("tri.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    for i in 0..300 {
        std::fs::create_dir_all(dir.join(format!("d{i}"))).unwrap();
    }
    let shapes = |n: usize| {
        (0..n)
            .map(|_| r#"<shape type="obj"><string name="filename" value="tri.obj"/></shape>"#)
            .collect::<Vec<_>>()
            .join("\n")
    };
    let same = "<path value=\"d0\"/>\n".repeat(300);
    std::fs::write(dir.join("scene.xml"), scene(&(same + &shapes(300)))).unwrap();
    let s = xml::load_file(&dir.join("scene.xml"), &[]).unwrap();
    assert_eq!(s.shapes.len(), 300);
    // d0, the scene's directory: two looks, once.
    assert!(
        s.loaded.path_lookups <= 4,
        "{} lookups",
        s.loaded.path_lookups
    );
    let distinct: String = (0..300)
        .map(|i| format!("<path value=\"d{i}\"/>\n"))
        .collect();
    std::fs::write(dir.join("scene.xml"), scene(&(distinct + &shapes(1)))).unwrap();
    let e = xml::load_file(&dir.join("scene.xml"), &[])
        .unwrap_err()
        .to_string();
    // The scene's directory and the working directory are listed first: d254 is the 257th.
    assert!(
        e.contains("scene.xml:263:") && e.contains("refray searches at most 256"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `n` `<default>`s, each defined as the one before it, the last used by the integrator.
fn chained_defaults(n: usize) -> String {
    let mut text = String::from("<default name=\"p0\" value=\"3\"/>\n");
    for i in 1..n {
        writeln!(text, "<default name=\"p{i}\" value=\"$p{}\"/>", i - 1).unwrap();
    }
    scene("").replace(
        "<scene version=\"3.0.0\">\n    <integrator type=\"whitted\"/>",
        &format!(
            "<scene version=\"3.0.0\">\n{text}<integrator type=\"whitted\"><integer name=\"max_depth\" value=\"$p{}\"/></integrator>",
            n - 1
        ),
    )
}

/// 60 000 chained `<default>`s (a 2.4 MB file) took minutes: each substitution and each
/// `<default>` scanned every parameter defined before it. Lookups are counted now: a few per
/// `$` and per `<default>`, so ten times the defaults cost ten times the lookups.
#[test]
fn chained_defaults_load_in_linear_work() {
    let lookups = |n: usize| {
        let text = chained_defaults(n);
        let s = xml::load_str(&text, Path::new("."), "defaults.xml", &[]).unwrap();
        assert_eq!(s.max_depth, 3);
        assert_eq!(s.loaded.bytes, text.len() as u64);
        s.loaded.name_lookups
    };
    let (small, large) = (lookups(6000), lookups(60_000));
    assert!(large <= 2_000_000, "60 000 defaults: {large} lookups");
    assert!(
        large <= 11 * small,
        "6000 defaults: {small} lookups, 60 000: {large}"
    );
}
