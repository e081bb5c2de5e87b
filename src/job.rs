//! One render from a scene file to its output files (EXR, PNG preview, JSON sidecar): what
//! `refray render` and `refray references` run. The three files are one set
//! ([`crate::atomic`]): a failed or killed job leaves the previous set or the new one.
//!
//! No output replaces an input: the loader returns every file it read for the scene
//! ([`xml::Loaded::inputs`]: the scene file, included files, meshes, bitmaps, environment maps,
//! spectrum files, wherever they were found), and [`load`] refuses the job if any output is one
//! of them, before anything is written. The same list, hashed, goes into the sidecar
//! ([`Sidecar::inputs`]) and `refray references`' manifest.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::bail;

use crate::accel::AccelKind;
use crate::atomic;
use crate::film::Window;
use crate::integrator::Robust;
use crate::limits;
use crate::margins;
use crate::methods::Methods;
use crate::output::{self, InputFile, OutputNames, Sidecar, SidecarSettings};
use crate::render::{self, RenderSettings, RenderStats};
use crate::scene::Scene;
use crate::scene::xml;

/// Everything one render needs besides the scene file's contents.
#[derive(Clone, Debug)]
pub struct RenderJob {
    pub scene: PathBuf,
    /// The EXR to write; the PNG and JSON go beside it.
    pub output: PathBuf,
    /// `-D name=value` overrides of the scene's `<default>`s.
    pub defines: Vec<(String, String)>,
    /// Samples per pixel overriding the sampler's `sample_count` (rounded up to a square).
    pub spp: Option<u32>,
    pub accel: AccelKind,
    pub threads: Option<usize>,
    pub crop: Option<Window>,
    pub methods: Methods,
    /// `--whitted`: replace a non-`whitted` integrator by refray's (see
    /// [`xml::IntegratorPolicy::SubstituteWhitted`]) instead of refusing the scene.
    pub whitted: bool,
    /// No progress bar, notes or summary on stderr.
    pub quiet: bool,
    /// The most pixels the render (the film or its crop) may have
    /// ([`limits::DEFAULT_MAX_PIXELS`] by default, at most [`limits::MAX_PIXELS`]).
    pub max_pixels: u64,
    /// The most rays the render may cast, estimated before and counted during it
    /// ([`limits::DEFAULT_MAX_RAYS`] by default).
    pub max_rays: u64,
    /// The most primitives and texels the scene may load ([`limits::LoadLimits`], the
    /// defaults unless raised).
    pub load_limits: limits::LoadLimits,
    /// `--margins`: write the decision-margin map beside RGB ([`crate::margins`]), counting
    /// the samples with margins below this threshold; `None` writes RGB alone.
    pub margins: Option<f64>,
}

/// What a finished job wrote and measured.
#[derive(Clone, Debug)]
pub struct JobReport {
    pub stats: RenderStats,
    /// The JSON sidecar, as written.
    pub sidecar: Sidecar,
}

/// A job with its scene loaded and the files it was read from: what [`render`] renders.
#[derive(Clone, Debug)]
pub struct LoadedJob {
    job: RenderJob,
    scene: Scene,
    integrator_substitution: Option<xml::IntegratorSubstitution>,
    names: OutputNames,
    load_seconds: f64,
    /// Every file the scene was read from, the scene file first, with its SHA-256.
    pub inputs: Vec<InputFile>,
}

/// Loads, renders and writes one job: [`load`], then [`render`].
///
/// # Errors
/// A scene error (file, line, what is wrong), bad settings, an output that would replace an
/// input, or an I/O failure; a failed job leaves the previous output set as it was.
pub fn run(job: &RenderJob) -> anyhow::Result<JobReport> {
    render(load(job)?)
}

/// Checks the job's settings, loads its scene and hashes the files it was read from.
///
/// # Errors
/// Bad settings, a scene error, or an output (EXR, PNG, JSON) that is the same file as one the
/// scene was read from (through any name, link or hard link) or as another output.
pub fn load(job: &RenderJob) -> anyhow::Result<LoadedJob> {
    match job.threads {
        Some(0) => bail!("--threads must be at least 1"),
        Some(t) if t > limits::MAX_THREADS => {
            bail!(
                "--threads {t}: refray runs at most {} threads",
                limits::MAX_THREADS
            )
        }
        _ => {}
    }
    if job.max_pixels > limits::MAX_PIXELS {
        bail!(
            "--max-pixels {}: refray renders at most {} pixels at once (pixel indices are 32-bit); \
             split the image with --crop",
            job.max_pixels,
            limits::MAX_PIXELS
        );
    }
    let names = OutputNames::new(&job.output)?;
    let t_load = Instant::now();
    let policy = if job.whitted {
        xml::IntegratorPolicy::SubstituteWhitted
    } else {
        xml::IntegratorPolicy::RequireWhitted
    };
    #[cfg(feature = "mutations")]
    crate::scene::spectrum::EMISSION_D65_MUTATION.store(
        job.methods.mutation == Some(crate::methods::Mutation::SpectrumEmissionD65),
        std::sync::atomic::Ordering::Relaxed,
    );
    #[cfg(feature = "mutations")]
    crate::jpeg::DRAFT_DECODE_MUTATION.store(
        job.methods.mutation == Some(crate::methods::Mutation::JpegDraftDecode),
        std::sync::atomic::Ordering::Relaxed,
    );
    #[cfg_attr(not(feature = "mutations"), allow(unused_mut))]
    let xml::Loaded {
        mut scene,
        substitution: integrator_substitution,
        inputs,
    } = xml::load_file_limited(
        &job.scene,
        &job.defines,
        policy,
        job.methods.anchor.policy(),
        &job.load_limits,
    )?;
    #[cfg(feature = "mutations")]
    if let Some(m) = job.methods.mutation {
        scene.filter = m.filter(scene.filter);
        m.camera_and_film(&mut scene);
        m.geometry(&mut scene);
    }
    let load_seconds = t_load.elapsed().as_secs_f64();
    // Nothing is written yet: every output is checked against every file the loader read.
    let input_refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    atomic::refuse_overwrites(&[&names.exr, &names.png, &names.json], &input_refs)?;
    let inputs = inputs
        .iter()
        .map(|p| InputFile::hash(p))
        .collect::<anyhow::Result<_>>()?;
    Ok(LoadedJob {
        job: job.clone(),
        scene,
        integrator_substitution,
        names,
        load_seconds,
        inputs,
    })
}

/// Renders a loaded job and writes its output set.
///
/// # Errors
/// Bad settings (`--spp`, `--crop`, the pixel or ray limits), a non-finite pixel, or an I/O
/// failure; a failed job leaves the previous output set as it was.
pub fn render(loaded: LoadedJob) -> anyhow::Result<JobReport> {
    let LoadedJob {
        job,
        scene,
        integrator_substitution,
        names,
        load_seconds,
        inputs,
    } = loaded;
    atomic::stop_point("loaded", false);
    let mut notes = scene.notes.clone();
    // `+ 0.0` writes −0 as 0.
    let anchor = (scene.anchor != glam::DVec3::ZERO).then(|| (scene.anchor + 0.0).to_array());
    if let Some([x, y, z]) = anchor {
        // One line, even with --quiet: positions in the scene are relative to it.
        eprintln!(
            "note: the scene lies far from the origin; refray renders it in coordinates \
             relative to the anchor ({x}, {y}, {z})"
        );
    }
    if let Some(s) = &integrator_substitution {
        // Always on stderr, even with --quiet: the image is not what the file asks for.
        eprintln!("note: {s}");
    }
    let samples_per_axis = match job.spp {
        Some(0) => bail!("--spp must be at least 1"),
        Some(spp) if spp > limits::MAX_SAMPLES_PER_PIXEL => bail!(
            "--spp {spp}: refray takes at most {} samples per pixel",
            limits::MAX_SAMPLES_PER_PIXEL
        ),
        Some(spp) => {
            let n = xml::samples_per_axis(spp);
            if n * n != spp {
                notes.push(format!("--spp {spp} rounded up to {} = {n}×{n}", n * n));
            }
            n
        }
        None => scene.samples_per_axis,
    };
    let full = (scene.camera.width, scene.camera.height);
    let window = job.crop.unwrap_or(Window {
        x: 0,
        y: 0,
        width: full.0,
        height: full.1,
    });
    let fits = |a: u32, b: u32, n: u32| u64::from(a) + u64::from(b) <= u64::from(n);
    if !fits(window.x, window.width, full.0) || !fits(window.y, window.height, full.1) {
        bail!(
            "--crop {},{},{},{} reaches outside the {}×{} image",
            window.x,
            window.y,
            window.width,
            window.height,
            full.0,
            full.1
        );
    }
    let pixels = u64::from(window.width) * u64::from(window.height);
    if pixels > job.max_pixels {
        bail!(
            "refusing to render {}×{} = {pixels} pixels, more than the limit of {} \
             (raise it with --max-pixels N, up to {}, or render tiles with --crop)",
            window.width,
            window.height,
            job.max_pixels,
            limits::MAX_PIXELS
        );
    }
    if !job.quiet {
        for note in &notes {
            crate::errln!("note: {note}");
        }
        #[cfg(feature = "mutations")]
        if let Some(m) = job.methods.mutation {
            crate::errln!(
                "warning: rendering with the deliberate error {m:?} (for validation tests only)"
            );
        }
    }

    // A margin map's settings are checked before anything is traced.
    if let Some(threshold) = job.margins {
        if job.methods.policy(&scene).is_some() {
            bail!(
                "--margins measures refray's own decisions; it cannot be combined with the \
                 classic methods (--offset, --sphere, --triangle, --fresnel, --anchor off)"
            );
        }
        if !(threshold > 0.0 && threshold.is_finite()) {
            bail!("--margin-threshold {threshold}: expected a positive number");
        }
    }

    let t_build = Instant::now();
    let accel = job
        .methods
        .build_intersector(job.accel, &scene.primitives)?;
    let build_seconds = t_build.elapsed().as_secs_f64();

    let settings = RenderSettings {
        samples_per_axis,
        threads: job.threads,
        progress: !job.quiet,
        window: job.crop,
    };
    let (image, stats, estimate) = match job.methods.policy(&scene) {
        None => render::render_budgeted(&scene, accel.as_ref(), &settings, Robust, job.max_rays)?,
        Some(variants) => {
            render::render_budgeted(&scene, accel.as_ref(), &settings, variants, job.max_rays)?
        }
    };
    atomic::stop_point("rendered", false);
    if let Some(k) = image.pixels.iter().position(|p| !p.is_finite()) {
        let (x, y) = (k as u32 % image.width, k as u32 / image.width);
        bail!(
            "pixel ({}, {}) is {} (not finite), and {} pixel(s) in all; refray writes no image \
             with non-finite values. The scene's values overflow the f32 arithmetic refray \
             renders in (e.g. an intensity or a distance near 3.4e38)",
            window.x + x,
            window.y + y,
            image.pixels[k],
            image.pixels.iter().filter(|p| !p.is_finite()).count()
        );
    }

    let map = match job.margins {
        None => None,
        Some(threshold) => {
            let pool = render::thread_pool(job.threads, scene.max_depth)?;
            let whitted = crate::integrator::Whitted::new(&scene, accel.as_ref(), Robust);
            let t = Instant::now();
            let map = margins::margin_map(
                &whitted,
                window,
                samples_per_axis,
                threshold,
                &pool,
                !job.quiet,
            );
            if !job.quiet {
                crate::errln!(
                    "margins: {} of {} pixels have a sample with a margin below {threshold:e} \
                     ({:.2} s)",
                    map.flagged(),
                    map.min.len(),
                    t.elapsed().as_secs_f64()
                );
            }
            Some(map)
        }
    };

    let (out, png, json) = (&names.exr, &names.png, &names.json);
    let exr_bytes = output::encode_exr_window_with(&image, window, full, map.as_ref())?;
    let png_bytes = output::encode_png(&image)?;
    // The loader lists the scene file first, hashed with the other inputs (a pipe has none).
    let scene_sha256 = inputs.first().and_then(|i| i.sha256.clone());
    let sidecar = Sidecar {
        schema_version: crate::conventions::get().schema_version.render_sidecar,
        scene: job.scene.display().to_string(),
        scene_sha256,
        output: out.display().to_string(),
        exr_sha256: output::sha256_hex(&exr_bytes),
        png_sha256: output::sha256_hex(&png_bytes),
        refray_version: env!("CARGO_PKG_VERSION").into(),
        settings: SidecarSettings {
            width: full.0,
            height: full.1,
            crop: job.crop,
            samples_per_axis,
            spp: samples_per_axis * samples_per_axis,
            max_depth: scene.max_depth,
            filter: Some(scene.filter.to_string()),
            accel: serde_json::to_value(job.accel)?,
            threads: stats.threads,
            simd: Some(crate::simd::current()),
            methods: serde_json::to_value(job.methods)?,
            defines: job
                .defines
                .iter()
                .map(|(k, v)| format!("{k}={v}"))
                .collect(),
        },
        inputs,
        primitives: scene.primitives.len(),
        anchor,
        notes,
        integrator_substitution,
        load_seconds,
        build_seconds,
        stats,
        work_estimate: Some(estimate),
        margins: map.as_ref().map(output::MarginSummary::of),
        merged_from: Vec::new(),
    };
    // One set: the previous EXR, PNG and JSON stay until all three new ones are in place.
    let json_bytes = output::encode_json(&sidecar)?;
    atomic::write_set(&[(out, &exr_bytes), (png, &png_bytes), (json, &json_bytes)])?;
    if !job.quiet {
        print_summary(out, png, json, window, samples_per_axis, &stats);
    }
    Ok(JobReport { stats, sidecar })
}

fn print_summary(out: &Path, png: &Path, json: &Path, window: Window, n: u32, stats: &RenderStats) {
    let r = &stats.rays;
    let m = |v: u64| v as f64 / 1e6;
    crate::errln!(
        "rendered {}×{} at {} spp ({n}×{n}) in {:.2} s on {} threads: {:.2} M rays \
         (camera {:.2} M, specular {:.2} M, shadow {:.2} M), {:.1} Mrays/s",
        window.width,
        window.height,
        n * n,
        stats.render_seconds,
        stats.threads,
        m(r.total()),
        m(r.camera),
        m(r.specular),
        m(r.shadow),
        stats.mrays_per_second
    );
    crate::errln!(
        "wrote {}, {}, {}",
        out.display(),
        png.display(),
        json.display()
    );
}
