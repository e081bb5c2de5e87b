//! `refray references`: renders every scene of a folder at reference quality into an output
//! folder with a manifest, and re-renders only what changed.
//!
//! A scene is up to date when its manifest entry's `hash` equals the SHA-256 over the scene
//! file, every file it names (`<string name="filename">`, e.g. OBJ meshes), the render settings
//! and refray's version, and its EXR is still there. The manifest also records the git commit
//! (when run inside a git checkout), the render time, and the Mitsuba validation verdict from
//! `validation/report/summary.json` if that report covers the scene.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

use crate::accel::AccelKind;
use crate::job::{self, RenderJob};
use crate::methods::Methods;

/// What to render and where.
#[derive(Clone, Debug)]
pub struct ReferenceOptions {
    pub scenes_dir: PathBuf,
    pub out_dir: PathBuf,
    /// Samples per pixel; `None` keeps each scene's own `sample_count`.
    pub spp: Option<u32>,
    pub accel: AccelKind,
    pub threads: Option<usize>,
    /// Re-render even what is up to date.
    pub force: bool,
    /// The validation report to take verdicts from, if it exists.
    pub validation_summary: PathBuf,
}

/// The files a scene file names through `filename` properties, resolved against its folder.
///
/// # Errors
/// If the scene file cannot be read or parsed.
pub fn scene_inputs(scene: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let text = std::fs::read_to_string(scene)
        .with_context(|| format!("cannot read {}", scene.display()))?;
    let doc = roxmltree::Document::parse(&text)
        .with_context(|| format!("{}: malformed XML", scene.display()))?;
    let base = scene.parent().unwrap_or(Path::new("."));
    let mut files: Vec<PathBuf> = doc
        .descendants()
        .filter(|n| n.has_tag_name("string") && n.attribute("name") == Some("filename"))
        .filter_map(|n| n.attribute("value"))
        .map(|v| base.join(v))
        .collect();
    files.sort();
    files.dedup();
    Ok(files)
}

fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn git_commit() -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(head) => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{head}-dirty") } else { head }
        }
        None => "unknown".into(),
    }
}

/// The validation verdict for scene `name` from a validation summary, if it covers the scene.
fn verdict(summary: Option<&Value>, name: &str) -> Value {
    let Some(scenes) = summary.and_then(|s| s["scenes"].as_array()) else {
        return json!({"verdict": "not validated"});
    };
    match scenes.iter().find(|s| s["name"] == name) {
        Some(s) => {
            let checks = s["checks"].as_array().cloned().unwrap_or_default();
            let has_refray = checks
                .iter()
                .any(|c| c["name"].as_str().is_some_and(|n| n.starts_with("refray")));
            let passed = has_refray && checks.iter().all(|c| c["passed"] == true);
            json!({
                "verdict": if passed { "pass" } else { "fail" },
                "mode": summary.and_then(|v| v["mode"].as_str()),
                "width": s["width"], "height": s["height"], "spp": s["spp"],
            })
        }
        None => json!({"verdict": "not validated"}),
    }
}

/// Renders what is out of date; returns the names of the scenes rendered.
///
/// # Errors
/// The first scene or I/O error; the manifest keeps every entry finished before it.
pub fn update(opts: &ReferenceOptions) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(&opts.out_dir)
        .with_context(|| format!("cannot create {}", opts.out_dir.display()))?;
    let manifest_path = opts.out_dir.join("manifest.json");
    let mut entries: BTreeMap<String, Value> = match std::fs::read_to_string(&manifest_path) {
        Ok(text) => serde_json::from_str::<Value>(&text)
            .ok()
            .and_then(|v| serde_json::from_value(v["scenes"].clone()).ok())
            .unwrap_or_default(),
        Err(_) => BTreeMap::new(),
    };
    let summary: Option<Value> = std::fs::read_to_string(&opts.validation_summary)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(&opts.scenes_dir)
        .with_context(|| format!("cannot list {}", opts.scenes_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    scenes.sort();
    let commit = git_commit();
    let settings = json!({ "spp": opts.spp });

    let mut rendered = Vec::new();
    for scene in &scenes {
        let name = scene
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut hasher = Sha256::new();
        let mut inputs = Vec::new();
        for file in std::iter::once(scene.clone()).chain(scene_inputs(scene)?) {
            let bytes = std::fs::read(&file)
                .with_context(|| format!("{}: cannot read {}", scene.display(), file.display()))?;
            hasher.update(file.file_name().unwrap_or_default().as_encoded_bytes());
            hasher.update(&bytes);
            inputs.push(json!({"path": file.display().to_string(), "sha256": sha256_hex(&bytes)}));
        }
        hasher.update(settings.to_string());
        hasher.update(env!("CARGO_PKG_VERSION"));
        let hash: String = hasher
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let exr = opts.out_dir.join(format!("{name}.exr"));
        let up_to_date = entries
            .get(&name)
            .is_some_and(|e| e["hash"] == hash.as_str())
            && exr.exists();
        if up_to_date && !opts.force {
            // The verdict may have changed since; refresh it without rendering.
            if let Some(e) = entries.get_mut(&name) {
                e["validation"] = verdict(summary.as_ref(), &name);
            }
            eprintln!("{name}: up to date");
            continue;
        }
        eprintln!("{name}: rendering");
        let job = RenderJob {
            scene: scene.clone(),
            output: exr.clone(),
            defines: vec![],
            spp: opts.spp,
            accel: opts.accel,
            threads: opts.threads,
            crop: None,
            methods: Methods::default(),
            quiet: false,
        };
        let report = job::run(&job)?;
        entries.insert(
            name.clone(),
            json!({
                "scene": scene.display().to_string(),
                "hash": hash,
                "inputs": inputs,
                "exr": format!("{name}.exr"),
                "settings": report.sidecar["settings"],
                "refray_version": env!("CARGO_PKG_VERSION"),
                "commit": commit,
                "render_seconds": report.stats.render_seconds,
                "validation": verdict(summary.as_ref(), &name),
            }),
        );
        crate::output::write_json(&manifest_path, &json!({ "scenes": entries }))?;
        rendered.push(name);
    }
    crate::output::write_json(&manifest_path, &json!({ "scenes": entries }))?;
    Ok(rendered)
}
