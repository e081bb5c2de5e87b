//! Tests of the PLY and serialized readers on files written here, on malformed files, and on
//! randomly damaged files (which must give `Ok` or `Err`, never a panic or a huge allocation).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::io::Write;

use proptest::prelude::*;

use super::ply::read_ply;
use super::serialized::{read_serialized, serialized_shape_count};
use super::{Location, Mesh, MeshError};

// ---------------------------------------------------------------------------------------------
// The largest single allocation made by the current thread while armed, so the fuzz test can
// check that a lying count does not turn into a huge allocation. Unarmed, it only forwards.

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_size(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_size(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_size(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

fn note_size(size: usize) {
    // `try_with`: the thread-locals may already be gone while a thread shuts down.
    if ARMED.try_with(Cell::get).unwrap_or(false) {
        let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// Runs `f` and returns its result with the largest single allocation it made.
fn largest_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    LARGEST.with(|l| l.set(0));
    ARMED.with(|a| a.set(true));
    let out = f();
    ARMED.with(|a| a.set(false));
    (out, LARGEST.with(Cell::get))
}

// ---------------------------------------------------------------------------------------------
// A small PLY writer: each element has property declarations ("float x",
// "list uchar int vertex_indices") and records of numbers, where a list is its length followed
// by its items.

#[derive(Clone, Copy, Debug, PartialEq)]
enum Enc {
    Ascii,
    Le,
    Be,
}

struct El<'a> {
    name: &'a str,
    props: &'a [&'a str],
    records: Vec<Vec<f64>>,
}

fn put(out: &mut Vec<u8>, enc: Enc, ty: &str, v: f64) {
    macro_rules! bin {
        ($t:ty) => {{
            let x = v as $t;
            out.extend(if enc == Enc::Be {
                x.to_be_bytes().to_vec()
            } else {
                x.to_le_bytes().to_vec()
            });
        }};
    }
    if enc == Enc::Ascii {
        if matches!(ty, "float" | "double" | "float32" | "float64") {
            write!(out, "{v:?} ").unwrap();
        } else {
            write!(out, "{} ", v as i64).unwrap();
        }
        return;
    }
    match ty {
        "char" | "int8" => bin!(i8),
        "uchar" | "uint8" => bin!(u8),
        "short" | "int16" => bin!(i16),
        "ushort" | "uint16" => bin!(u16),
        "int" | "int32" => bin!(i32),
        "uint" | "uint32" => bin!(u32),
        "float" | "float32" => bin!(f32),
        "double" | "float64" => bin!(f64),
        "half" => {
            // Only values exact in half precision are written with this.
            let h = half_bits(v as f32);
            out.extend(if enc == Enc::Be {
                h.to_be_bytes()
            } else {
                h.to_le_bytes()
            });
        }
        _ => panic!("test writer: unknown type {ty}"),
    }
}

fn half_bits(v: f32) -> u16 {
    let b = v.to_bits();
    let sign = ((b >> 16) & 0x8000) as u16;
    if v == 0.0 {
        return sign;
    }
    let exp = ((b >> 23) & 0xff) as i32 - 127 + 15;
    let frac = ((b >> 13) & 0x3ff) as u16;
    sign | ((exp as u16) << 10) | frac
}

fn write_ply(enc: Enc, elements: &[El]) -> Vec<u8> {
    let mut out = Vec::new();
    let format = match enc {
        Enc::Ascii => "ascii",
        Enc::Le => "binary_little_endian",
        Enc::Be => "binary_big_endian",
    };
    writeln!(
        out,
        "ply\nformat {format} 1.0\ncomment written by the tests"
    )
    .unwrap();
    for el in elements {
        writeln!(out, "element {} {}", el.name, el.records.len()).unwrap();
        for p in el.props {
            writeln!(out, "property {p}").unwrap();
        }
    }
    writeln!(out, "end_header").unwrap();
    for el in elements {
        for rec in &el.records {
            let mut vals = rec.iter().copied();
            for p in el.props {
                let words: Vec<&str> = p.split_whitespace().collect();
                if words[0] == "list" {
                    let n = vals.next().unwrap();
                    put(&mut out, enc, words[1], n);
                    for _ in 0..n as usize {
                        put(&mut out, enc, words[2], vals.next().unwrap());
                    }
                } else {
                    put(&mut out, enc, words[0], vals.next().unwrap());
                }
            }
            if enc == Enc::Ascii {
                out.push(b'\n');
            }
        }
    }
    out
}

/// A triangle, a quad and a pentagon over 8 vertices with normals and texture coordinates.
fn polygon_mesh(enc: Enc, real: &str) -> Vec<u8> {
    let vprops: Vec<String> = ["x", "y", "z", "nx", "ny", "nz", "u", "v"]
        .iter()
        .map(|n| format!("{real} {n}"))
        .collect();
    let vprops: Vec<&str> = vprops.iter().map(String::as_str).collect();
    let vertices = (0..8)
        .map(|i| {
            let f = f64::from(i);
            vec![
                f * 0.5,
                1.0 - f,
                0.25 * f,
                0.0,
                0.0,
                1.0,
                f / 8.0,
                1.0 - f / 8.0,
            ]
        })
        .collect();
    write_ply(
        enc,
        &[
            El {
                name: "vertex",
                props: &vprops,
                records: vertices,
            },
            El {
                name: "face",
                props: &["list uchar int vertex_indices"],
                records: vec![
                    vec![3.0, 0.0, 1.0, 2.0],
                    vec![4.0, 0.0, 1.0, 2.0, 3.0],
                    vec![5.0, 3.0, 4.0, 5.0, 6.0, 7.0],
                ],
            },
        ],
    )
}

fn expect_err(result: Result<Mesh, MeshError>, needle: &str) -> MeshError {
    match result {
        Ok(_) => panic!("expected an error containing {needle:?}, got a mesh"),
        Err(e) => {
            assert!(
                e.to_string().contains(needle),
                "error {e} does not contain {needle:?}"
            );
            e
        }
    }
}

const TRI_PROPS: &[&str] = &["float x", "float y", "float z"];

fn tri_vertices() -> Vec<Vec<f64>> {
    vec![
        vec![0.0, 0.0, 0.0],
        vec![1.0, 0.0, 0.0],
        vec![0.0, 1.0, 0.0],
    ]
}

fn one_triangle(enc: Enc, face: Vec<f64>) -> Vec<u8> {
    write_ply(
        enc,
        &[
            El {
                name: "vertex",
                props: TRI_PROPS,
                records: tri_vertices(),
            },
            El {
                name: "face",
                props: &["list uchar int vertex_indices"],
                records: vec![face],
            },
        ],
    )
}

// ---------------------------------------------------------------------------------------------
// PLY: valid files

#[test]
fn ply_polygons_in_every_encoding_and_precision() {
    let reference = read_ply(&polygon_mesh(Enc::Ascii, "double")).unwrap();
    assert_eq!(
        reference.triangles,
        vec![
            [0, 1, 2],
            [0, 1, 2],
            [0, 2, 3],
            [3, 4, 5],
            [3, 5, 6],
            [3, 6, 7]
        ]
    );
    assert_eq!(reference.positions.len(), 8);
    assert_eq!(reference.positions[3], [1.5, -2.0, 0.75]);
    assert_eq!(reference.normals.as_ref().unwrap()[5], [0.0, 0.0, 1.0]);
    assert_eq!(reference.uvs.as_ref().unwrap()[4], [0.5, 0.5]);
    assert!(reference.attributes.is_empty());
    assert!(
        reference.notes.iter().any(|n| n.contains("2 faces")),
        "{:?}",
        reference.notes
    );
    for enc in [Enc::Ascii, Enc::Le, Enc::Be] {
        for real in ["float", "double", "float32", "float64"] {
            let mesh = read_ply(&polygon_mesh(enc, real)).unwrap();
            assert_eq!(mesh, reference, "{enc:?} {real}");
        }
    }
}

#[test]
fn ply_double_positions_keep_their_precision() {
    let x = 0.1f64 + 1e-12;
    for enc in [Enc::Ascii, Enc::Le, Enc::Be] {
        let file = write_ply(
            enc,
            &[El {
                name: "vertex",
                props: &["double x", "double y", "double z"],
                records: vec![vec![x, -x, 1e300]],
            }],
        );
        let mesh = read_ply(&file).unwrap();
        assert_eq!(mesh.positions, vec![[x, -x, 1e300]], "{enc:?}");
        assert!(mesh.triangles.is_empty());
    }
}

#[test]
fn ply_every_integer_index_type() {
    for (count, item) in [
        ("uchar", "char"),
        ("uint8", "uint8"),
        ("char", "short"),
        ("ushort", "ushort"),
        ("short", "int16"),
        ("int", "uint"),
        ("uint", "int32"),
        ("uint16", "uint32"),
        ("int8", "uint16"),
    ] {
        let decl = format!("list {count} {item} vertex_index");
        for enc in [Enc::Ascii, Enc::Le, Enc::Be] {
            let file = write_ply(
                enc,
                &[
                    El {
                        name: "vertex",
                        props: TRI_PROPS,
                        records: tri_vertices(),
                    },
                    El {
                        name: "face",
                        props: &[&decl],
                        records: vec![vec![3.0, 2.0, 1.0, 0.0]],
                    },
                ],
            );
            let mesh = read_ply(&file).unwrap();
            assert_eq!(mesh.triangles, vec![[2, 1, 0]], "{decl} {enc:?}");
        }
    }
}

#[test]
fn ply_texture_coordinate_names() {
    for (u, v) in [("u", "v"), ("s", "t"), ("texture_u", "texture_v")] {
        let pu = format!("float {u}");
        let pv = format!("float {v}");
        let file = write_ply(
            Enc::Le,
            &[El {
                name: "vertex",
                props: &["float x", "float y", "float z", &pu, &pv],
                records: vec![vec![0.0, 0.0, 0.0, 0.25, 0.75]],
            }],
        );
        let mesh = read_ply(&file).unwrap();
        assert_eq!(mesh.uvs, Some(vec![[0.25, 0.75]]), "{u} {v}");
        assert!(mesh.attributes.is_empty(), "{u}: {:?}", mesh.attributes);
    }
    // Two of nx, ny, nz are no normals.
    let file = write_ply(
        Enc::Le,
        &[El {
            name: "vertex",
            props: &["float x", "float y", "float z", "float nx", "float ny"],
            records: vec![vec![0.0; 5]],
        }],
    );
    assert_eq!(read_ply(&file).unwrap().normals, None);
}

fn srgb(v: f64) -> f32 {
    (if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }) as f32
}

#[test]
fn ply_attributes_are_grouped_as_mitsuba_groups_them() {
    for enc in [Enc::Ascii, Enc::Le, Enc::Be] {
        let file = write_ply(
            enc,
            &[
                El {
                    name: "vertex",
                    props: &[
                        "float x",
                        "float y",
                        "float z",
                        "uchar red",
                        "uchar green",
                        "uchar blue",
                        "float foo_x",
                        "float foo_y",
                        "float foo_z",
                        "float bar_r",
                        "float bar_g",
                        "float bar_b",
                        "float w_0",
                        "float pair_x",
                        "float pair_y",
                        "float quality",
                    ],
                    records: vec![
                        vec![
                            0.0, 0.0, 0.0, 255.0, 0.0, 128.0, 1.0, 2.0, 3.0, 0.1, 0.2, 0.3, 7.0,
                            1.0, 1.0, 5.0,
                        ],
                        vec![
                            1.0, 0.0, 0.0, 10.0, 20.0, 30.0, 4.0, 5.0, 6.0, 0.4, 0.5, 0.6, 8.0,
                            1.0, 1.0, 5.0,
                        ],
                        vec![
                            0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 7.0, 8.0, 9.0, 0.7, 0.8, 0.9, 9.0, 1.0,
                            1.0, 5.0,
                        ],
                    ],
                },
                El {
                    name: "face",
                    props: &[
                        "float id_1",
                        "list uchar uint vertex_indices",
                        "ushort r",
                        "ushort g",
                        "ushort b",
                        "ushort a",
                    ],
                    records: vec![vec![
                        42.0, 4.0, 0.0, 1.0, 2.0, 0.0, 65535.0, 0.0, 0.0, 65535.0,
                    ]],
                },
                El {
                    name: "material",
                    props: &["float shininess", "list uchar float values"],
                    records: vec![vec![1.0, 2.0, 0.5, 0.5]],
                },
            ],
        );
        let mesh = read_ply(&file).unwrap();
        let names: Vec<&str> = mesh.attributes.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            [
                "vertex_color",
                "vertex_foo",
                "vertex_bar_color",
                "vertex_w",
                "face_color",
                "face_id"
            ],
            "{enc:?}"
        );
        let color = mesh.attribute("vertex_color").unwrap();
        assert_eq!(color.dim, 3);
        assert_eq!(
            color.values[..6],
            // uchar colours stay raw in Mitsuba 3.9.1 (checked with `mi.traverse`).
            [255.0, 0.0, 128.0, 10.0, 20.0, 30.0]
        );
        let foo = mesh.attribute("vertex_foo").unwrap();
        assert_eq!((foo.dim, &foo.values[3..6]), (3, &[4.0f32, 5.0, 6.0][..]));
        assert_eq!(mesh.attribute("vertex_w").unwrap().values, [7.0, 8.0, 9.0]);
        // The quad is two triangles; each carries the face's values.
        assert_eq!(mesh.triangles.len(), 2);
        let face_color = mesh.attribute("face_color").unwrap();
        assert_eq!(face_color.dim, 4);
        assert_eq!(face_color.values, [1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0]);
        assert_eq!(mesh.attribute("face_id").unwrap().values, [42.0, 42.0]);
        let notes = mesh.notes.join("\n");
        assert!(notes.contains("vertex_pair"), "{notes}");
        assert!(notes.contains("quality"), "{notes}");
    }
}

#[test]
fn ply_integer_positions_are_converted_like_mitsuba() {
    let file = write_ply(
        Enc::Le,
        &[El {
            name: "vertex",
            props: &["uchar x", "short y", "half z"],
            records: vec![vec![255.0, 16384.0, 0.5]],
        }],
    );
    let mesh = read_ply(&file).unwrap();
    // Mitsuba 3.9.1 (scalar_rgb and llvm_ad_rgb, `mi.traverse` of the loaded mesh): a uchar
    // stays 255, other integers are normalised and sRGB-decoded.
    let [x, y, z] = mesh.positions[0];
    assert_eq!((x, z), (255.0, 0.5));
    assert!((y - f64::from(srgb(16384.0 / 32767.0))).abs() < 1e-6, "{y}");
}

#[test]
fn ply_skips_other_elements_and_accepts_crlf_headers() {
    let mut file = b"ply\r\nformat ascii 1.0\r\nobj_info made by hand\r\nelement camera 1\r\n\
        property float view_px\r\nproperty list uchar int junk\r\nelement vertex 3\r\n\
        property float x\r\nproperty float y\r\nproperty float z\r\nelement face 1\r\n\
        property list uchar int vertex_index\r\nend_header\r\n"
        .to_vec();
    file.extend(b"1.5 2 7 8\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n");
    let mesh = read_ply(&file).unwrap();
    assert_eq!(mesh.triangles, vec![[0, 1, 2]]);
    assert_eq!(mesh.positions[1], [1.0, 0.0, 0.0]);
}

// ---------------------------------------------------------------------------------------------
// PLY: malformed files, each with its own error

#[test]
fn ply_header_errors() {
    let cases: &[(&[u8], &str)] = &[
        (b"", "empty"),
        (b"\x89PNG\r\n", "does not start with \"ply\""),
        (b"ply\nformat ascii 1.0\n", "no end_header"),
        (b"ply\nformat xml 1.0\nend_header\n", "unknown format \"xml\""),
        (b"ply\nformat ascii 2.0\nend_header\n", "unknown PLY version"),
        (b"ply\nend_header\n", "no \"format\" line"),
        (b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", "before any"),
        (
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n",
            "unknown type \"float128\"",
        ),
        (
            b"ply\nformat ascii 1.0\nelement vertex -1\nend_header\n",
            "invalid count \"-1\"",
        ),
        (
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float x\nend_header\n",
            "duplicate property \"x\"",
        ),
        (
            b"ply\nformat ascii 1.0\nelement face 1\nproperty list float int vertex_index\nend_header\n",
            "count type must be an integer",
        ),
        (b"ply\nformat ascii 1.0\nbogus\nend_header\n", "unknown header keyword"),
        (
            b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\nend_header\n0 0\n",
            "no scalar property \"x\"",
        ),
    ];
    for (file, needle) in cases {
        expect_err(read_ply(file), needle);
    }
    // Header errors name their line.
    let e = expect_err(
        read_ply(b"ply\nformat ascii 1.0\ncomment\nelement vertex 1\nproperty quux x\n"),
        "unknown type",
    );
    assert_eq!(e.at, Location::Line(5));
}

#[test]
fn ply_data_errors_name_line_or_byte() {
    // ASCII: an index out of range on line 14 (the face, after 10 header and 3 vertex lines).
    let mut file = one_triangle(Enc::Ascii, vec![3.0, 0.0, 1.0, 7.0]);
    let e = expect_err(read_ply(&file), "vertex index 7 is out of range");
    assert_eq!(e.at, Location::Line(14), "{e}");
    assert!(e.to_string().contains("element \"face\" #0"), "{e}");

    // Binary: the same, at the byte where the face starts.
    file = one_triangle(Enc::Le, vec![3.0, 0.0, 1.0, 3.0]);
    let e = expect_err(read_ply(&file), "out of range");
    assert_eq!(e.at, Location::Byte((file.len() - 13) as u64), "{e}");

    expect_err(
        read_ply(&one_triangle(Enc::Le, vec![2.0, 0.0, 1.0])),
        "at least 3 vertices",
    );
    expect_err(
        read_ply(&one_triangle(Enc::Ascii, vec![3.0, 0.0, 1.0, -1.0])),
        "vertex index -1",
    );
    // Truncated binary data.
    let file = one_triangle(Enc::Be, vec![3.0, 0.0, 1.0, 2.0]);
    let e = expect_err(
        read_ply(&file[..file.len() - 2]),
        "list length 3 is more than the rest of the file can hold",
    );
    assert_eq!(e.at, Location::Byte((file.len() - 12) as u64));
    // A scalar after a list, cut off.
    let face_q = |enc| {
        write_ply(
            enc,
            &[
                El {
                    name: "vertex",
                    props: TRI_PROPS,
                    records: tri_vertices(),
                },
                El {
                    name: "face",
                    props: &["list uchar int vertex_indices", "float q_x"],
                    records: vec![vec![3.0, 0.0, 1.0, 2.0, 0.5]; 2],
                },
            ],
        )
    };
    let file = face_q(Enc::Le);
    let e = expect_err(read_ply(&file[..file.len() - 1]), "ends in the middle");
    assert_eq!(e.at, Location::Byte((file.len() - 4) as u64));
    assert!(e.to_string().contains("#1, property \"q_x\""), "{e}");
    // Trailing bytes.
    let mut long = file.clone();
    long.push(0);
    expect_err(read_ply(&long), "1 bytes of trailing data");
    let mut long = one_triangle(Enc::Ascii, vec![3.0, 0.0, 1.0, 2.0]);
    long.extend(b"5\n");
    expect_err(read_ply(&long), "trailing values");
    // A list longer than the file.
    let mut file = write_ply(
        Enc::Le,
        &[
            El {
                name: "vertex",
                props: TRI_PROPS,
                records: tri_vertices(),
            },
            El {
                name: "face",
                props: &["list uint int vertex_indices"],
                records: vec![vec![3.0, 0.0, 1.0, 2.0]],
            },
        ],
    );
    let at = file.len() - 16;
    file[at..at + 4].copy_from_slice(&4_000_000_000u32.to_le_bytes());
    expect_err(read_ply(&file), "list length 4000000000");
}

#[test]
fn ply_value_errors() {
    let ascii = |body: &str| {
        let mut f = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n\
            property float y\nproperty uchar z\nend_header\n"
            .to_vec();
        f.extend(body.as_bytes());
        f
    };
    expect_err(
        read_ply(&ascii("0 0 300\n")),
        "300 is out of range for uchar",
    );
    expect_err(
        read_ply(&ascii("0 zero 1\n")),
        "\"zero\" is not a float value",
    );
    let e = expect_err(read_ply(&ascii("\n\nnan 0 1\n")), "non-finite position");
    assert_eq!(e.at, Location::Line(10), "{e}");
    expect_err(read_ply(&ascii("inf 0 1\n")), "non-finite position");
    expect_err(read_ply(&ascii("0 0\n")), "ends in the middle");
}

#[test]
fn ply_huge_counts_are_refused_before_allocating() {
    let mut file = b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\n\
        property float x\nproperty float y\nproperty float z\nend_header\n"
        .to_vec();
    file.resize(1024, 0);
    let (result, largest) = largest_allocation(|| read_ply(&file));
    let e = expect_err(result, "claims 1000000000 records");
    let data_start = file.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    assert_eq!(e.at, Location::Byte(data_start as u64));
    assert!(
        largest > 0 && largest < 64 * 1024,
        "largest allocation {largest}"
    );
    let huge = b"ply\nformat ascii 1.0\nelement vertex 18446744073709551615\nproperty float x\n\
        end_header\n";
    expect_err(read_ply(huge), "claims 18446744073709551615 records");
}

// ---------------------------------------------------------------------------------------------
// Serialized: a writer for the documented layout

#[derive(Clone, Default)]
struct Shape {
    name: &'static str,
    double: bool,
    positions: Vec<[f64; 3]>,
    normals: Option<Vec<[f64; 3]>>,
    uvs: Option<Vec<[f64; 2]>>,
    colors: Option<Vec<[f64; 3]>>,
    triangles: Vec<[u32; 3]>,
    extra_flags: u32,
}

fn payload(s: &Shape, version: u16) -> Vec<u8> {
    let mut flags = s.extra_flags | if s.double { 0x2000 } else { 0x1000 };
    flags |= if s.normals.is_some() { 1 } else { 0 };
    flags |= if s.uvs.is_some() { 2 } else { 0 };
    flags |= if s.colors.is_some() { 8 } else { 0 };
    let mut out = flags.to_le_bytes().to_vec();
    if version == 4 {
        out.extend(s.name.as_bytes());
        out.push(0);
    }
    out.extend((s.positions.len() as u64).to_le_bytes());
    out.extend((s.triangles.len() as u64).to_le_bytes());
    let mut reals = |vals: &mut dyn Iterator<Item = f64>| {
        for v in vals {
            if s.double {
                out.extend(v.to_le_bytes());
            } else {
                out.extend((v as f32).to_le_bytes());
            }
        }
    };
    reals(&mut s.positions.iter().flatten().copied());
    if let Some(n) = &s.normals {
        reals(&mut n.iter().flatten().copied());
    }
    if let Some(uv) = &s.uvs {
        reals(&mut uv.iter().flatten().copied());
    }
    if let Some(c) = &s.colors {
        reals(&mut c.iter().flatten().copied());
    }
    for t in &s.triangles {
        for i in t {
            out.extend(i.to_le_bytes());
        }
    }
    out
}

fn zlib(data: &[u8]) -> Vec<u8> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(data).unwrap();
    z.finish().unwrap()
}

/// A serialized file from already-built (possibly damaged) payloads.
fn write_serialized_payloads(version: u16, payloads: &[Vec<u8>]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut offsets = Vec::new();
    for p in payloads {
        offsets.push(out.len() as u64);
        out.extend(0x041Cu16.to_le_bytes());
        out.extend(version.to_le_bytes());
        out.extend(zlib(p));
    }
    for o in &offsets {
        if version == 4 {
            out.extend(o.to_le_bytes());
        } else {
            out.extend((*o as u32).to_le_bytes());
        }
    }
    out.extend((offsets.len() as u32).to_le_bytes());
    out
}

fn write_serialized(version: u16, shapes: &[Shape]) -> Vec<u8> {
    let payloads: Vec<Vec<u8>> = shapes.iter().map(|s| payload(s, version)).collect();
    write_serialized_payloads(version, &payloads)
}

fn two_shapes() -> Vec<Shape> {
    vec![
        Shape {
            name: "first",
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            ..Shape::default()
        },
        Shape {
            name: "second",
            double: true,
            positions: vec![
                [0.1, 0.2, 0.3],
                [1.0 + 1e-12, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
            normals: Some(vec![[0.0, 0.0, 1.0]; 4]),
            uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]),
            colors: Some(vec![[0.5, 0.5, 0.5]; 4]),
            triangles: vec![[0, 1, 2], [2, 1, 3]],
            extra_flags: 0x0010,
        },
    ]
}

#[test]
fn serialized_two_shapes_by_index() {
    for version in [3, 4] {
        let file = write_serialized(version, &two_shapes());
        assert_eq!(serialized_shape_count(&file).unwrap(), 2);
        let first = read_serialized(&file, 0).unwrap();
        assert_eq!(first.name, if version == 4 { "first" } else { "" });
        assert!(!first.face_normals_flag);
        assert_eq!(first.mesh.triangles, vec![[0, 1, 2]]);
        assert_eq!(first.mesh.positions[1], [1.0, 0.0, 0.0]);
        assert_eq!(first.mesh.normals, None);
        assert_eq!(first.mesh.uvs, None);

        let second = read_serialized(&file, 1).unwrap();
        assert_eq!(second.name, if version == 4 { "second" } else { "" });
        assert!(second.face_normals_flag);
        let m = &second.mesh;
        assert_eq!(
            m.positions[1],
            [1.0 + 1e-12, 0.0, 0.0],
            "double precision kept"
        );
        assert_eq!(m.positions[0], [0.1, 0.2, 0.3]);
        assert_eq!(m.normals.as_ref().unwrap()[3], [0.0, 0.0, 1.0]);
        assert_eq!(m.uvs.as_ref().unwrap()[3], [1.0, 1.0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [2, 1, 3]]);
        assert!(m.attributes.is_empty(), "colours are dropped");
        assert!(m.notes.iter().any(|n| n.contains("colours")));

        let e = read_serialized(&file, 2).unwrap_err();
        assert!(
            e.to_string().contains("shape index 2 is out of range"),
            "{e}"
        );
    }
}

#[test]
fn serialized_errors() {
    let good = write_serialized(4, &two_shapes());
    let check = |bytes: &[u8], index: u32, needle: &str| {
        let e = read_serialized(bytes, index).unwrap_err();
        assert!(e.to_string().contains(needle), "{e} lacks {needle:?}");
        e
    };
    let mut bad = good.clone();
    bad[0] = 0x1D;
    check(&bad, 0, "format id 0x041d");
    let mut bad = good.clone();
    bad[2] = 5;
    check(&bad, 0, "unsupported serialized version 5");
    check(&good[..3], 0, "ends inside a shape header");
    // A table claiming more shapes than the file holds.
    let mut bad = good.clone();
    let n = bad.len();
    bad[n - 4..].copy_from_slice(&1_000_000u32.to_le_bytes());
    check(&bad, 1, "claims 1000000 shapes");
    // An offset past the table.
    let mut bad = good.clone();
    bad[n - 12..n - 4].copy_from_slice(&(n as u64).to_le_bytes());
    check(&bad, 1, "outside the file");
    // A cut compressed stream.
    let first_len = zlib(&payload(&two_shapes()[0], 4)).len() + 4;
    check(&good[..first_len - 6], 0, "ends inside");
    // Corrupt DEFLATE data.
    let mut bad = good.clone();
    bad[4] ^= 0xFF;
    check(&bad, 0, "corrupt compressed data");

    let shape = |f: &dyn Fn(&mut Shape)| {
        let mut s = two_shapes()[0].clone();
        f(&mut s);
        write_serialized(4, &[s])
    };
    let e = check(
        &shape(&|s| s.triangles[0] = [0, 1, 3]),
        0,
        "triangle #0 [0, 1, 3] has a vertex index out of range",
    );
    assert!(matches!(e.at, Location::Decompressed { shape: 0, .. }));
    check(
        &shape(&|s| s.positions[2][1] = f64::NAN),
        0,
        "vertex #2 has a non-finite position",
    );
    check(
        &shape(&|s| s.normals = Some(vec![[f64::INFINITY, 0.0, 0.0]; 3])),
        0,
        "non-finite normal",
    );

    // A payload claiming a billion vertices, in a file of a few hundred bytes.
    let mut p = payload(&two_shapes()[0], 4);
    let at = 4 + "first".len() + 1;
    p[at..at + 8].copy_from_slice(&1_000_000_000u64.to_le_bytes());
    let file = write_serialized_payloads(4, &[p]);
    let (result, largest) = largest_allocation(|| read_serialized(&file, 0));
    let e = result.unwrap_err();
    assert!(e.to_string().contains("claims 1000000000 vertices"), "{e}");
    assert!(largest < 64 * 1024, "largest allocation {largest}");
}

// ---------------------------------------------------------------------------------------------
// Damaged files: Ok or Err, never a panic, never a huge allocation

#[derive(Clone, Debug)]
enum Damage {
    Flip {
        at: usize,
        mask: u8,
    },
    Truncate {
        at: usize,
    },
    /// Overwrites bytes with a large little- or big-endian number, or (in text) a long digit run.
    Huge {
        at: usize,
        width: usize,
    },
    Insert {
        at: usize,
        byte: u8,
    },
}

fn damage_strategy() -> impl Strategy<Value = Damage> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(at, mask)| Damage::Flip { at, mask }),
        any::<usize>().prop_map(|at| Damage::Truncate { at }),
        (any::<usize>(), prop::sample::select(vec![1usize, 2, 4, 8]))
            .prop_map(|(at, width)| Damage::Huge { at, width }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, byte)| Damage::Insert { at, byte }),
    ]
}

fn apply(bytes: &mut Vec<u8>, damage: &[Damage]) {
    for d in damage {
        if bytes.is_empty() {
            return;
        }
        let len = bytes.len();
        match *d {
            Damage::Flip { at, mask } => bytes[at % len] ^= mask,
            Damage::Truncate { at } => bytes.truncate(at % len),
            Damage::Huge { at, width } => {
                let at = at % len;
                let end = (at + width).min(len);
                let digits = bytes[at].is_ascii_digit();
                for b in &mut bytes[at..end] {
                    *b = if digits { b'9' } else { 0x7f };
                }
            }
            Damage::Insert { at, byte } => bytes.insert(at % (len + 1), byte),
        }
    }
}

fn valid_plys() -> Vec<Vec<u8>> {
    let mut files = Vec::new();
    for enc in [Enc::Ascii, Enc::Le, Enc::Be] {
        files.push(polygon_mesh(enc, "float"));
        files.push(polygon_mesh(enc, "double"));
        files.push(write_ply(
            enc,
            &[
                El {
                    name: "vertex",
                    props: &[
                        "float x", "float y", "float z", "uchar r", "uchar g", "uchar b",
                    ],
                    records: vec![vec![0.0, 0.0, 0.0, 1.0, 2.0, 3.0]; 4],
                },
                El {
                    name: "face",
                    props: &["list uchar uint vertex_indices", "float q_x"],
                    records: vec![vec![4.0, 0.0, 1.0, 2.0, 3.0, 0.5]],
                },
            ],
        ));
    }
    files
}

/// What any damaged input may cost: a small multiple of its size (the readers reserve per
/// record) plus the serialized reader's fixed chunk.
fn allocation_bound(input_len: usize) -> usize {
    (1 << 20) + 64 * input_len
}

proptest! {
    #![proptest_config(crate::testing::proptest_config(3000))]

    #[test]
    fn damaged_ply_never_panics(
        which in 0usize..9,
        damage in prop::collection::vec(damage_strategy(), 1..4),
    ) {
        let mut file = valid_plys().swap_remove(which);
        apply(&mut file, &damage);
        let (result, largest) = largest_allocation(|| read_ply(&file));
        prop_assert!(largest <= allocation_bound(file.len()), "allocated {largest}");
        if let Ok(mesh) = result {
            let n = mesh.positions.len() as u32;
            prop_assert!(mesh.triangles.iter().flatten().all(|&i| i < n));
            prop_assert!(mesh.positions.iter().flatten().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn damaged_serialized_never_panics(
        version in prop::sample::select(vec![3u16, 4]),
        damage in prop::collection::vec(damage_strategy(), 1..4),
        inside in any::<bool>(),
        index in 0u32..3,
    ) {
        // Damage either the decompressed payload (reaching the counts and flags) or the file.
        let file = if inside {
            let mut payloads: Vec<Vec<u8>> =
                two_shapes().iter().map(|s| payload(s, version)).collect();
            let k = index as usize % 2;
            apply(&mut payloads[k], &damage);
            write_serialized_payloads(version, &payloads)
        } else {
            let mut f = write_serialized(version, &two_shapes());
            apply(&mut f, &damage);
            f
        };
        let (result, largest) = largest_allocation(|| read_serialized(&file, index));
        prop_assert!(largest <= allocation_bound(file.len()), "allocated {largest}");
        if let Ok(shape) = result {
            let n = shape.mesh.positions.len() as u32;
            prop_assert!(shape.mesh.triangles.iter().flatten().all(|&i| i < n));
        }
    }
}
