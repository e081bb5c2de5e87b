//! JPEG files decoded byte for byte as Mitsuba 3.9.1 decodes them: every file under
//! `tests/fixtures/jpeg/` against the texels Mitsuba's own `Bitmap` gave for it
//! (`validation/jpeg_fixtures.py` wrote them), and the files refray refuses.

use std::path::{Path, PathBuf};

use refray::texture::read_image;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/jpeg")
}

/// Mitsuba's decoding of `stem.jpg`: width, height, channels and texels.
fn mitsuba_bytes(stem: &Path) -> Option<(u32, u32, u32, Vec<u8>)> {
    let b = std::fs::read(stem.with_extension("mitsuba.bin")).ok()?;
    let word = |i: usize| u32::from_le_bytes(b[4 * i..4 * i + 4].try_into().unwrap());
    Some((word(0), word(1), word(2), b[12..].to_vec()))
}

fn jpegs() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(fixtures())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_fixture_decodes_to_mitsubas_bytes() {
    let files = jpegs();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    // Every kind the decoder must match is there (a missing file is a failure, not a pass).
    for kind in [
        "baseline-444",
        "baseline-422",
        "baseline-420",
        "baseline-440",
        "baseline-411",
        "progressive-444",
        "progressive-420",
        "restart-420",
        "arithmetic-420",
        "arithmetic-progressive-444",
        "grey",
        "grey-progressive",
        "rgb-no-transform",
        "exif-orientation-6",
        "optimized-q100-420",
        "cmyk",
    ] {
        assert!(names.iter().any(|n| n == kind), "no fixture {kind}.jpg");
    }
    let mut compared = 0;
    for path in &files {
        let stem = path.with_extension("");
        let bytes = std::fs::read(path).unwrap();
        let Some((w, h, c, want)) = mitsuba_bytes(&stem) else {
            continue;
        };
        let got = refray::jpeg::decode(&bytes, 1 << 20)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(
            (got.width, got.height, got.channels),
            (w, h, c),
            "{}",
            path.display()
        );
        let differ = got.data.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert_eq!(
            differ,
            0,
            "{}: {differ} of {} bytes differ from Mitsuba's",
            path.display(),
            want.len()
        );
        assert_eq!(got.data.len(), want.len());
        // The texture reader decodes with this decoder: raw texels are the bytes / 255.
        let img = read_image(path, true).unwrap();
        assert_eq!((img.width, img.height, img.channels), (w, h, c));
        for (t, &b) in img.data.iter().zip(&want) {
            assert_eq!(*t, (f64::from(b) / 255.0) as f32, "{}", path.display());
        }
        compared += 1;
    }
    assert!(compared >= 15, "only {compared} fixtures compared");
}

#[test]
fn cmyk_is_refused_as_mitsuba_refuses_it() {
    let path = fixtures().join("cmyk.jpg");
    // Mitsuba refuses it too (its message is kept beside the file).
    let mitsuba = std::fs::read_to_string(fixtures().join("cmyk.mitsuba.err")).unwrap();
    assert!(
        mitsuba.contains("Unsupported number of components"),
        "{mitsuba}"
    );
    let e = read_image(&path, false).unwrap_err();
    assert!(e.contains("cmyk.jpg") && e.contains("CMYK"), "{e}");
    assert!(refray::jpeg::header(&std::fs::read(&path).unwrap()).is_err());
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("refray-jpeg-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn truncated_and_corrupt_jpegs_are_refused_naming_the_file() {
    let good = std::fs::read(fixtures().join("baseline-420.jpg")).unwrap();
    let dir = scratch("bad");
    // Cut in the entropy-coded data: libjpeg would pad the image with grey and warn.
    let cut = dir.join("cut.jpg");
    std::fs::write(&cut, &good[..good.len() * 2 / 3]).unwrap();
    let e = read_image(&cut, false).unwrap_err();
    assert!(e.contains("cut.jpg") && e.contains("truncated"), "{e}");
    // A JPEG signature and nothing that parses.
    let junk = dir.join("junk.jpg");
    std::fs::write(&junk, b"\xff\xd8\xff\xe0\x00\x02garbage").unwrap();
    let e = read_image(&junk, false).unwrap_err();
    assert!(e.contains("junk.jpg") && e.contains("JPEG"), "{e}");
    // A header alone: the size is read, the decoding fails.
    let sos = good.windows(2).position(|w| w == [0xff, 0xda]).unwrap();
    let header_only = dir.join("header-only.jpg");
    std::fs::write(&header_only, &good[..sos]).unwrap();
    let e = read_image(&header_only, false).unwrap_err();
    assert!(e.contains("header-only.jpg"), "{e}");
    // More texels than the caller allows (37 × 23 here): refused before decoding.
    let e = refray::jpeg::decode(&good, 37 * 23 - 1).unwrap_err();
    assert!(e.contains("37×23") && e.contains("more than"), "{e}");
    assert!(refray::jpeg::decode(&good, 37 * 23).is_ok());
    std::fs::remove_dir_all(&dir).unwrap();
}
