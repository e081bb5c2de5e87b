//! The README's GNU parallel recipe for farming tiles, run here on the local machine (without
//! `-S hosts --workdir`, which only choose where each job runs): the merged image must equal
//! the full render bit for bit. Without `parallel` the test says so and passes, except in CI
//! (`CI=true`), where `scripts/test.sh` installs it and its absence is a failure.

mod common;

use std::path::Path;
use std::process::Command;

/// The README's `parallel …` command and the `refray merge` line after it.
fn readme_recipe() -> (String, String) {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let start = readme
        .find("parallel -S")
        .expect("README has the parallel recipe");
    let block = &readme[start..readme[start..].find("```").unwrap() + start];
    let mut lines = block.lines();
    let mut parallel = String::new();
    for line in lines.by_ref() {
        parallel.push_str(line.trim_end_matches('\\'));
        if !line.ends_with('\\') {
            break;
        }
    }
    let merge = lines.next().expect("a merge line").trim().to_string();
    (parallel, merge)
}

#[test]
fn the_readme_parallel_recipe_reproduces_the_full_render() {
    if Command::new("parallel").arg("--version").output().is_err() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "GNU parallel is missing in CI (scripts/test.sh installs it)"
        );
        eprintln!("skipped: GNU parallel is not installed (apt-get install parallel)");
        return;
    }
    let (recipe, merge) = readme_recipe();
    // Run the jobs here: drop the remote hosts and their shared working directory.
    let hosts_at = recipe.find("-S ").unwrap();
    let quote_at = recipe.find(" '").unwrap();
    let local = format!("{}--will-cite{}", &recipe[..hosts_at], &recipe[quote_at..]);
    assert!(local.contains("--crop {1},{2},480,320"), "{local}");

    let dir = common::scratch_dir("farm");
    std::fs::create_dir(dir.join("tiles")).unwrap();
    // The recipe's tiles cover 1920×1280: the diffuse plane at that size, one sample per pixel.
    let scene = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/diffuse-plane.xml"),
    )
    .unwrap()
    .replace(
        r#"name="width" value="480""#,
        r#"name="width" value="1920""#,
    )
    .replace(
        r#"name="height" value="320""#,
        r#"name="height" value="1280""#,
    )
    .replace(r#"name="spp" value="16""#, r#"name="spp" value="1""#);
    std::fs::write(dir.join("scene.xml"), scene).unwrap();
    let bin = Path::new(env!("CARGO_BIN_EXE_refray")).parent().unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let sh = |cmd: &str| {
        let out = Command::new("bash")
            .args(["-c", cmd])
            .current_dir(&dir)
            .env("PATH", &path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{cmd}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    sh(&local);
    sh(&merge);
    sh("refray render scene.xml -q -o whole.exr");
    let merged = refray::output::read_exr(&dir.join("full.exr")).unwrap();
    let whole = refray::output::read_exr(&dir.join("whole.exr")).unwrap();
    assert_eq!((merged.width, merged.height), (1920, 1280));
    let bits = |img: &refray::render::Image| -> Vec<u32> {
        img.pixels
            .iter()
            .flat_map(|p| p.to_array().map(f32::to_bits))
            .collect()
    };
    assert!(
        bits(&merged) == bits(&whole),
        "the merged tiles differ from the full render"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
