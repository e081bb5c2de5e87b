//! A bounded fuzz harness over every reader of untrusted bytes: the Mitsuba XML loader, OBJ,
//! PLY and serialized meshes, and EXR images. Seeds are the repository's own files (and small
//! generated ones); each case mutates one seed with a deterministic generator (byte flips,
//! insertions, deletions, duplicated and truncated spans, interesting numbers) and asserts that
//! the reader returns `Ok` or `Err` without panicking. Allocation is bounded by the readers'
//! own checks (a count or image size is checked against the bytes present before allocating):
//! an allocation the machine cannot satisfy aborts this process, failing the test. Each reader
//! runs a fixed number of cases ([`CASES`]) from a fixed seed of its own, so that every run
//! reads the same inputs, however fast the machine is.

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use common::{Rng, scratch_dir};
use glam::DMat4;

/// The cases of one reader (each of the slowest, OBJ and EXR, writes a file: about 12 s in all
/// on 2 loaded cores).
const CASES: usize = 3000;

/// Numbers that often sit on a boundary of a reader's arithmetic.
const INTERESTING: [&[u8]; 10] = [
    b"0",
    b"-1",
    b"4294967295",
    b"2147483648",
    b"1e39",
    b"nan",
    b"-0",
    b"65536",
    b"99999999999",
    b"\xff\xff\xff\x7f",
];

fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = seed.to_vec();
    let rounds = 1 + (rng.next_u64() % 4) as usize;
    for _ in 0..rounds {
        let len = v.len().max(1);
        let at = (rng.next_u64() as usize) % len;
        match rng.next_u64() % 6 {
            0 if !v.is_empty() => {
                let i = at.min(v.len() - 1);
                v[i] ^= 1 << (rng.next_u64() % 8);
            }
            1 => v.insert(at.min(v.len()), rng.next_u64() as u8),
            2 if !v.is_empty() => {
                let end = (at + 1 + (rng.next_u64() % 16) as usize).min(v.len());
                v.drain(at.min(v.len())..end);
            }
            3 if !v.is_empty() => {
                let end = (at + 1 + (rng.next_u64() % 64) as usize).min(v.len());
                let span = v[at.min(v.len())..end].to_vec();
                let to = (rng.next_u64() as usize) % v.len();
                v.splice(to..to, span);
            }
            4 => v.truncate(at),
            _ => {
                let n = INTERESTING[(rng.next_u64() as usize) % INTERESTING.len()];
                let at = at.min(v.len());
                let end = (at + n.len()).min(v.len());
                v.splice(at..end, n.iter().copied());
            }
        }
    }
    v
}

/// Runs `read` on [`CASES`] mutations of `seeds` drawn from `seed`; panics name the case (its
/// bytes are saved beside).
fn fuzz(name: &str, seeds: &[Vec<u8>], seed: u64, mut read: impl FnMut(&[u8])) {
    let mut rng = Rng::new(seed);
    for cases in 0..CASES {
        let input = mutate(&seeds[cases % seeds.len()], &mut rng);
        if catch_unwind(AssertUnwindSafe(|| read(&input))).is_err() {
            let keep = std::env::temp_dir().join(format!("refray-fuzz-{name}-{cases}"));
            std::fs::write(&keep, &input).unwrap();
            panic!(
                "{name}: case {cases} panicked; input saved to {}",
                keep.display()
            );
        }
    }
}

fn repo(path: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

#[test]
fn xml_loader_never_panics() {
    let seeds: Vec<Vec<u8>> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes"))
            .unwrap()
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "xml"))
            .map(|p| std::fs::read(p).unwrap())
            .collect();
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    fuzz("xml", &seeds, 1, |bytes| {
        let text = String::from_utf8_lossy(bytes);
        // Keep images tiny: a mutated width of 10⁹ is the render's limit to check, not the loader's.
        let _ = refray::scene::xml::load_str(&text, &base, "fuzz.xml", &[]);
    });
}

#[test]
fn obj_reader_never_panics() {
    let dir = scratch_dir("obj");
    let seeds = vec![
        repo("scenes/meshes/tetrahedron.obj"),
        repo("scenes/meshes/prism.obj"),
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\nf -1 -2 -3\n".to_vec(),
    ];
    let path = dir.join("m.obj");
    fuzz("obj", &seeds, 2, |bytes| {
        std::fs::write(&path, bytes).unwrap();
        let _ =
            refray::scene::obj::load_obj(&path, (&DMat4::IDENTITY, &DMat4::IDENTITY), false, true);
        let _ =
            refray::scene::obj::load_obj(&path, (&DMat4::IDENTITY, &DMat4::IDENTITY), true, false);
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn mesh_readers_never_panic() {
    let ascii = b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
        .to_vec();
    let mut binary = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\n\
property double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\n\
property float nz\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n"
        .to_vec();
    for p in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in p {
            binary.extend_from_slice(&c.to_le_bytes());
        }
        for c in [0.0f32, 0.0, 1.0] {
            binary.extend_from_slice(&c.to_le_bytes());
        }
    }
    binary.push(3);
    for i in 0u32..3 {
        binary.extend_from_slice(&i.to_le_bytes());
    }
    fuzz("ply", &[ascii, binary], 3, |bytes| {
        let _ = refray::scene::mesh::ply::read_ply(bytes);
    });
    // Serialized meshes: the format's header and a zlib stream, mutated.
    let mut ser = vec![0x1C, 0x04, 0x04, 0x00];
    ser.extend_from_slice(&[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
    fuzz("serialized", &[ser], 4, |bytes| {
        let _ = refray::scene::mesh::serialized::read_serialized(bytes, 0);
    });
}

#[test]
fn exr_reader_never_panics() {
    let dir = scratch_dir("exr");
    let image = refray::render::Image {
        width: 5,
        height: 3,
        pixels: (0..15).map(|i| glam::Vec3::splat(i as f32 * 0.1)).collect(),
    };
    let tile = refray::film::Window {
        x: 2,
        y: 1,
        width: 5,
        height: 3,
    };
    let seeds = vec![
        refray::output::encode_exr_window(&image, tile, (8, 6)).unwrap(),
        refray::output::encode_exr_window(
            &image,
            refray::film::Window { x: 0, y: 0, ..tile },
            (5, 3),
        )
        .unwrap(),
    ];
    let path = dir.join("f.exr");
    fuzz("exr", &seeds, 5, |bytes| {
        std::fs::write(&path, bytes).unwrap();
        if let Ok((img, window, full)) = refray::output::read_exr_window(&path) {
            assert_eq!(
                img.pixels.len() as u64,
                u64::from(window.width) * u64::from(window.height)
            );
            assert!(u64::from(full.0) * u64::from(full.1) <= refray::output::MAX_PIXELS);
        }
    });
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn jpeg_reader_never_panics() {
    // Seeds: the JPEG fixtures of every kind (baseline, progressive, arithmetic, restart, grey,
    // CMYK, …). A case either decodes to the size its header gives or is refused.
    let seeds: Vec<Vec<u8>> = [
        "baseline-420",
        "progressive-420",
        "arithmetic-progressive-444",
        "restart-420",
        "grey-progressive",
        "cmyk",
    ]
    .iter()
    .map(|k| repo(&format!("tests/fixtures/jpeg/{k}.jpg")))
    .collect();
    fuzz("jpeg", &seeds, 6, |bytes| {
        if let Ok(d) = refray::jpeg::decode(bytes, 1 << 16) {
            let header = refray::jpeg::header(bytes).unwrap();
            assert_eq!(
                (d.width, d.height, d.channels),
                (header.width, header.height, header.channels)
            );
            assert_eq!(
                d.data.len() as u64,
                u64::from(d.width) * u64::from(d.height) * u64::from(d.channels)
            );
        }
    });
}
