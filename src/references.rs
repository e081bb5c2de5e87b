//! `refray references`: renders every scene of a folder at reference quality into an output
//! folder with a manifest, and re-renders only what changed.
//!
//! A scene is up to date when its manifest entry's `hash` equals the SHA-256 over the name and
//! SHA-256 of every file the loader read for it (the scene file, included files, meshes,
//! bitmaps, environment maps, spectrum files: [`crate::job::LoadedJob::inputs`], the list the
//! render's own sidecar records and its outputs are checked against), the render settings and
//! refray's version, and its EXR is still there; telling needs the scene loaded, not rendered.
//! No scene's input may be the manifest. The manifest also records the git commit
//! (when run inside a git checkout), the render time, and the Mitsuba validation verdict from
//! `validation/report/summary.json` if that report covers the scene.
//!
//! Both files carry a `schema_version` (`conventions.json`); a manifest or summary of another
//! version, or one that is not what its version says, is an error naming the file, never
//! silently taken for "nothing rendered yet" or "not validated".

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::accel::AccelKind;
use crate::atomic;
use crate::conventions;
use crate::job::{self, RenderJob};
use crate::methods::Methods;
use crate::output::{self, InputFile, SidecarSettings};

/// `manifest.json`: one entry per scene, by the scene file's stem.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    pub schema_version: u32,
    pub scenes: BTreeMap<String, ManifestEntry>,
}

/// One reference image and what it was rendered from.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ManifestEntry {
    pub scene: String,
    /// SHA-256 over the inputs, the settings and refray's version (the module doc).
    pub hash: String,
    pub inputs: Vec<InputFile>,
    /// The EXR, relative to the manifest's folder.
    pub exr: String,
    pub settings: SidecarSettings,
    pub refray_version: String,
    pub commit: String,
    pub render_seconds: f64,
    pub validation: Verdict,
}

/// What the Mitsuba validation said about a scene (`verdict`: pass, fail or not validated).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub verdict: String,
    /// The validation run's mode and the size it checked, when it covered the scene.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spp: Option<u32>,
}

/// The part of `validation/report/summary.json` (written by `validation/validate.py`) that
/// verdicts are taken from; its other fields are ignored.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ValidationSummary {
    pub schema_version: u32,
    pub mode: String,
    pub scenes: Vec<ValidatedScene>,
}

/// One scene of a validation run.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ValidatedScene {
    pub name: String,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub checks: Vec<ValidationCheck>,
}

/// One check of a validated scene.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ValidationCheck {
    pub name: String,
    pub passed: bool,
}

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
    /// Write each reference's margin map at this threshold ([`crate::margins`]).
    pub margins: Option<f64>,
}

fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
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
fn verdict(summary: Option<&ValidationSummary>, name: &str) -> Verdict {
    let not_validated = Verdict {
        verdict: "not validated".into(),
        mode: None,
        width: None,
        height: None,
        spp: None,
    };
    let Some(summary) = summary else {
        return not_validated;
    };
    match summary.scenes.iter().find(|s| s.name == name) {
        Some(s) => {
            // A summary of Mitsuba's self-checks alone has no refray check: not a pass.
            let has_refray = s.checks.iter().any(|c| c.name.starts_with("refray"));
            let passed = has_refray && s.checks.iter().all(|c| c.passed);
            Verdict {
                verdict: if passed { "pass" } else { "fail" }.into(),
                mode: Some(summary.mode.clone()),
                width: Some(s.width),
                height: Some(s.height),
                spp: Some(s.spp),
            }
        }
        None => not_validated,
    }
}

/// The manifest in `path`; an empty one if there is no such file.
///
/// # Errors
/// If the file exists but cannot be read, is not JSON, or is not a manifest of this version.
pub fn read_manifest(path: &Path) -> anyhow::Result<Manifest> {
    let version = conventions::get().schema_version.reference_manifest;
    if !path.exists() {
        return Ok(Manifest {
            schema_version: version,
            scenes: BTreeMap::new(),
        });
    }
    output::read_versioned_json(path, version)
}

/// The validation summary in `path`, if there is one.
///
/// # Errors
/// If the file exists but is not a validation summary of this version.
pub fn read_validation_summary(path: &Path) -> anyhow::Result<Option<ValidationSummary>> {
    if !path.exists() {
        return Ok(None);
    }
    let version = conventions::get().schema_version.validation_summary;
    output::read_versioned_json(path, version).map(Some)
}

/// Renders what is out of date; returns the names of the scenes rendered.
///
/// # Errors
/// The first scene or I/O error; the manifest keeps every entry finished before it.
pub fn update(opts: &ReferenceOptions) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(&opts.out_dir)
        .with_context(|| format!("cannot create {}", opts.out_dir.display()))?;
    let manifest_path = opts.out_dir.join("manifest.json");
    let mut manifest = read_manifest(&manifest_path)?;
    let summary = read_validation_summary(&opts.validation_summary)?;
    let mut scenes: Vec<PathBuf> = std::fs::read_dir(&opts.scenes_dir)
        .with_context(|| format!("cannot list {}", opts.scenes_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    scenes.sort();
    // A scene's sidecar is `NAME.json`, so a scene named like the manifest would replace it.
    let manifest_stem = manifest_path.file_stem().unwrap_or_default();
    if let Some(clash) = scenes.iter().find(|s| s.file_stem() == Some(manifest_stem)) {
        anyhow::bail!(
            "{}: its reference sidecar would overwrite {}; rename the scene",
            clash.display(),
            manifest_path.display()
        );
    }
    let commit = git_commit();
    // What the hash covers besides the files: the settings that change the image.
    let settings = serde_json::json!({ "spp": opts.spp, "margins": opts.margins });

    let mut rendered = Vec::new();
    for scene in &scenes {
        let name = scene
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let exr = opts.out_dir.join(format!("{name}.exr"));
        let job = RenderJob {
            scene: scene.clone(),
            output: exr.clone(),
            defines: vec![],
            spp: opts.spp,
            accel: opts.accel,
            threads: opts.threads,
            crop: None,
            methods: Methods::default(),
            whitted: false,
            quiet: false,
            max_pixels: crate::limits::DEFAULT_MAX_PIXELS,
            max_rays: crate::limits::DEFAULT_MAX_RAYS,
            load_limits: crate::limits::LoadLimits::default(),
            margins: opts.margins,
        };
        // The files the loader read for the scene: its outputs were checked against them, and
        // so is the manifest.
        let loaded = job::load(&job)?;
        let input_paths: Vec<&Path> = loaded.inputs.iter().map(|i| Path::new(&i.path)).collect();
        atomic::refuse_overwrites(&[&manifest_path], &input_paths)?;
        let mut hasher = Sha256::new();
        for input in &loaded.inputs {
            let path = Path::new(&input.path);
            hasher.update(path.file_name().unwrap_or_default().as_encoded_bytes());
            hasher.update(input.sha256.as_deref().unwrap_or_default());
        }
        hasher.update(settings.to_string());
        hasher.update(env!("CARGO_PKG_VERSION"));
        let hash = hex(&hasher.finalize());
        let up_to_date = manifest.scenes.get(&name).is_some_and(|e| e.hash == hash) && exr.exists();
        if up_to_date && !opts.force {
            // The verdict may have changed since; refresh it without rendering.
            if let Some(e) = manifest.scenes.get_mut(&name) {
                e.validation = verdict(summary.as_ref(), &name);
            }
            crate::errln!("{name}: up to date");
            continue;
        }
        crate::errln!("{name}: rendering");
        let report = job::render(loaded)?;
        manifest.scenes.insert(
            name.clone(),
            ManifestEntry {
                scene: scene.display().to_string(),
                hash,
                inputs: report.sidecar.inputs,
                exr: format!("{name}.exr"),
                settings: report.sidecar.settings,
                refray_version: env!("CARGO_PKG_VERSION").into(),
                commit: commit.clone(),
                render_seconds: report.stats.render_seconds,
                validation: verdict(summary.as_ref(), &name),
            },
        );
        output::write_json(&manifest_path, &manifest)?;
        rendered.push(name);
    }
    output::write_json(&manifest_path, &manifest)?;
    Ok(rendered)
}
