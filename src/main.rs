//! The `refray` command line: render a Mitsuba 3 XML scene to EXR + PNG + JSON.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};

use refray::accel::AccelKind;
use refray::assemble::{self, Tile};
use refray::compare::{self, Tolerance};
use refray::film::Window;
use refray::job::{self, RenderJob};
use refray::limits;
#[cfg(feature = "mutations")]
use refray::methods::Mutation;
use refray::methods::{
    AnchorMethod, FresnelMethod, Methods, OffsetMethod, PrimitiveMethods, SphereMethod,
    TriangleMethod,
};
use refray::references::{self, ReferenceOptions};
use refray::{atomic, output};

#[derive(Parser, Debug)]
#[command(
    name = "refray",
    version,
    about = "A Whitted reference ray tracer validated against Mitsuba 3"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a Mitsuba 3 XML scene to a float32 linear-RGB EXR, with an sRGB PNG preview and a
    /// JSON sidecar (settings and statistics) beside it.
    Render(RenderArgs),
    /// Compare a test image against a reference EXR: error metrics, a false-colour difference
    /// PNG, JSON, and an exit code from thresholds (0 every given threshold holds, 1 one is
    /// exceeded, 2 error, 3 no threshold given: metrics only, no verdict).
    Compare(CompareArgs),
    /// Assemble crop-window tiles (`render --crop`) into the full image, checking that they
    /// cover it exactly once.
    Merge(MergeArgs),
    /// Render every scene of a folder into reference images with a manifest (scene hashes,
    /// settings, version, commit, time, validation verdict); only what changed is re-rendered.
    References(ReferencesArgs),
}

#[derive(clap::Args, Debug)]
struct ReferencesArgs {
    /// The folder of scene files.
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Where the references and manifest.json go.
    #[arg(short, long, default_value = "references")]
    output: PathBuf,
    /// Samples per pixel (default: each scene's own sample_count).
    #[arg(long)]
    spp: Option<u32>,
    /// Intersector, as for `render --accel`.
    #[arg(long, value_enum, default_value = "bvh")]
    accel: AccelKind,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Re-render every scene, even those that are up to date.
    #[arg(long)]
    force: bool,
    /// The validation summary to take verdicts from.
    #[arg(long, default_value = "validation/report/summary.json")]
    validation: PathBuf,
    /// Write each reference's decision-margin map beside its RGB (as `render --margins`).
    #[arg(long)]
    margins: bool,
    /// The threshold the maps count samples below (`render --margin-threshold`).
    #[arg(long, value_name = "M", default_value_t = refray::margins::DEFAULT_THRESHOLD, value_parser = parse_threshold)]
    margin_threshold: f64,
}

#[derive(clap::Args, Debug)]
struct CompareArgs {
    /// The image under test (EXR).
    test: PathBuf,
    /// The reference image (EXR).
    reference: PathBuf,
    /// Write a false-colour map of |test − reference| here (PNG).
    #[arg(long)]
    diff: Option<PathBuf>,
    /// Write the metrics and the verdict here (JSON).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Per-pixel absolute tolerance for `fraction_over`.
    #[arg(long, default_value_t = 1e-3, value_parser = parse_threshold)]
    tolerance_abs: f64,
    /// Per-pixel relative tolerance for `fraction_over`.
    #[arg(long, default_value_t = 1e-2, value_parser = parse_threshold)]
    tolerance_rel: f64,
    /// Fail if the relative MSE exceeds this.
    #[arg(long, value_parser = parse_threshold)]
    max_rel_mse: Option<f64>,
    /// Fail if the RMSE exceeds this.
    #[arg(long, value_parser = parse_threshold)]
    max_rmse: Option<f64>,
    /// Fail if the mean absolute error exceeds this.
    #[arg(long, value_parser = parse_threshold)]
    max_mae: Option<f64>,
    /// Fail if any channel of any pixel differs by more than this.
    #[arg(long, value_parser = parse_threshold)]
    max_abs: Option<f64>,
    /// Fail if more than this fraction of pixels is outside the per-pixel tolerance.
    #[arg(long, value_parser = parse_threshold)]
    max_fraction_over: Option<f64>,
    /// Fail if the PSNR (dB) is below this.
    #[arg(long, value_parser = parse_threshold)]
    min_psnr: Option<f64>,
    /// Leave out of every metric and verdict the pixels whose margin in the reference's map
    /// (`render --margins`) lies below M: there a correct renderer may decide otherwise. The
    /// count is reported, and the diff image paints them cyan.
    #[arg(long, value_name = "M", value_parser = parse_threshold)]
    trust_margin: Option<f64>,
}

#[derive(clap::Args, Debug)]
struct MergeArgs {
    /// The tiles (EXR files written by `render --crop`, each with its JSON sidecar beside it;
    /// the sidecars must agree on everything but the crop, -o, --threads and --simd, the
    /// scene and its files compared by content, not by path).
    #[arg(required = true)]
    tiles: Vec<PathBuf>,
    /// The assembled image (EXR; a PNG preview and a JSON sidecar are written beside it).
    #[arg(short, long)]
    output: PathBuf,
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// The scene file (Mitsuba 3 XML; the README lists the supported subset).
    scene: PathBuf,
    /// Output EXR path; the PNG and JSON go beside it. Default: the scene's name with `.exr`,
    /// in the current directory.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Samples per pixel, overriding the sampler's `sample_count`; rounded up to a square N×N.
    #[arg(long)]
    spp: Option<u32>,
    /// Set a scene parameter, as Mitsuba's `-D name=value` (overrides `<default>`).
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    define: Vec<String>,
    /// Intersector: the native BVH, brute force, or Embree (if built with `--features embree`).
    #[arg(long, value_enum, default_value = "bvh")]
    accel: AccelKind,
    /// Worker threads (default: all cores). The image is identical for every count.
    #[arg(long)]
    threads: Option<usize>,
    /// Render only the pixels [x, x+w) × [y, y+h) of the image, e.g. `--crop 0,0,480,320`;
    /// the tile is bit-identical to that part of the full render (see `refray merge`).
    #[arg(long, value_name = "X,Y,W,H", value_parser = parse_window)]
    crop: Option<Window>,
    /// Where coordinates are rounded to f32: `auto` (default: relative to the scene's anchor,
    /// near its geometry) or `off` (in world coordinates, as f32 renderers hold a scene; for
    /// comparison only).
    #[arg(long, value_enum, default_value = "auto")]
    anchor: AnchorMethod,
    /// Ray-origin offset: `error-bound` (default: past the hit point's rounding-error bound),
    /// `fixed[:EPS]` (a fixed distance, 1e-3 by default) or `scene:FRACTION` (of the scene's
    /// bounding-box diagonal). The alternatives exist to show where they fail.
    #[arg(long, value_name = "METHOD", default_value = "error-bound", value_parser = OffsetMethod::parse)]
    offset: OffsetMethod,
    /// Sphere intersection: robust (default: Haines et al.'s stable quadratic in f64) or the
    /// textbook f32 quadratic (for comparison only; native intersectors only).
    #[arg(long, value_enum, default_value = "robust")]
    sphere: SphereMethod,
    /// Triangle intersection: watertight (default: Woop, Benthin & Wald) or Möller–Trumbore
    /// (for comparison only; native intersectors only).
    #[arg(long, value_enum, default_value = "watertight")]
    triangle: TriangleMethod,
    /// Fresnel reflectance: exact (default) or Schlick's approximation (for comparison only).
    #[arg(long, value_enum, default_value = "exact")]
    fresnel: FresnelMethod,
    /// A deliberate error, for the validation suite's mutation tests only (builds with the
    /// `mutations` feature only).
    #[cfg(feature = "mutations")]
    #[arg(long, value_enum)]
    mutate: Option<Mutation>,
    /// Refuse a render (the film, or its --crop window) of more pixels than this.
    #[arg(long, value_name = "N", default_value_t = limits::DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
    /// Refuse a render estimated to cast more rays than this, and stop one that reaches it.
    #[arg(long, value_name = "N", default_value_t = limits::DEFAULT_MAX_RAYS)]
    max_rays: u64,
    /// Refuse a scene of more primitives than this after instancing, or a mesh file declaring
    /// more vertices or triangles, before reading or flattening them.
    #[arg(long, value_name = "N", default_value_t = limits::DEFAULT_MAX_PRIMITIVES)]
    max_primitives: u64,
    /// Refuse an image file (texture or environment map) of more texels than this, from its
    /// header.
    #[arg(long, value_name = "N", default_value_t = limits::DEFAULT_MAX_TEXELS)]
    max_texels: u64,
    /// Refuse a scene whose image files hold more texels than this together, from their
    /// headers.
    #[arg(long, value_name = "N", default_value_t = limits::DEFAULT_MAX_SCENE_TEXELS)]
    max_scene_texels: u64,
    /// Render a scene written for another Mitsuba integrator (`path`, `volpath`, `direct`, …)
    /// with refray's Whitted integrator, keeping its max_depth (Mitsuba's path depth D becomes
    /// D − 2 specular bounces; −1 becomes 5); a scene without an integrator (which Mitsuba
    /// refuses to render) gets whitted's default depth, 5. The substitution is printed and
    /// recorded in the JSON sidecar.
    #[arg(long)]
    whitted: bool,
    /// SIMD level of the packet traversal (default: the best this CPU has). Every level
    /// gives the same image, bit for bit; this exists to check that.
    #[arg(long, value_enum)]
    simd: Option<refray::simd::Level>,
    /// Write the decision-margin map beside RGB in the EXR: channel `margin`, the smallest
    /// margin of a sample with weight in the pixel (the relative perturbation of the scene
    /// that could flip one of its decisions; docs/design.md §6), and `low_margin_weight`, the
    /// share of the pixel's filter weight from samples with margins below the threshold. RGB
    /// is the same bits either way.
    #[arg(long)]
    margins: bool,
    /// The threshold `low_margin_weight` and the sidecar's count use.
    #[arg(long, value_name = "M", default_value_t = refray::margins::DEFAULT_THRESHOLD, value_parser = parse_threshold, requires = "margins")]
    margin_threshold: f64,
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = atomic::clean_up_on_signals() {
        refray::errln!("error: {e:#}");
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Command::Render(args) => render_command(&args).map(|()| ExitCode::SUCCESS),
        Command::Compare(args) => compare_command(&args),
        Command::Merge(args) => merge_command(&args).map(|()| ExitCode::SUCCESS),
        Command::References(args) => references::update(&ReferenceOptions {
            scenes_dir: args.scenes,
            out_dir: args.output,
            spp: args.spp,
            accel: args.accel,
            threads: args.threads,
            force: args.force,
            validation_summary: args.validation,
            margins: args.margins.then_some(args.margin_threshold),
        })
        .map(|done| {
            refray::errln!("{} scene(s) rendered", done.len());
            ExitCode::SUCCESS
        }),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            refray::errln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn parse_window(s: &str) -> Result<Window, String> {
    let v: Vec<u32> = s
        .split(',')
        .map(|p| p.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected X,Y,W,H as four non-negative integers"))?;
    match v[..] {
        [x, y, width, height] if width > 0 && height > 0 => Ok(Window {
            x,
            y,
            width,
            height,
        }),
        _ => Err(format!("{s:?}: expected X,Y,W,H with W and H at least 1")),
    }
}

fn parse_defines(defs: &[String]) -> anyhow::Result<Vec<(String, String)>> {
    defs.iter()
        .map(|d| match d.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => bail!(
                "-D \"{}\": expected NAME=VALUE",
                refray::scene::error::echo(d)
            ),
        })
        .collect()
}

fn render_command(args: &RenderArgs) -> anyhow::Result<()> {
    refray::simd::force(args.simd)?;
    let output = match &args.output {
        Some(p) => p.clone(),
        None => PathBuf::from(
            args.scene
                .file_stem()
                .context("scene path has no file name")?,
        )
        .with_extension("exr"),
    };
    let job = RenderJob {
        scene: args.scene.clone(),
        output,
        defines: parse_defines(&args.define)?,
        spp: args.spp,
        accel: args.accel,
        threads: args.threads,
        crop: args.crop,
        methods: Methods {
            anchor: args.anchor,
            offset: args.offset,
            primitives: PrimitiveMethods {
                sphere: args.sphere,
                triangle: args.triangle,
            },
            fresnel: args.fresnel,
            #[cfg(feature = "mutations")]
            mutation: args.mutate,
        },
        whitted: args.whitted,
        quiet: args.quiet,
        max_pixels: args.max_pixels,
        max_rays: args.max_rays,
        load_limits: limits::LoadLimits {
            primitives: args.max_primitives,
            texels: args.max_texels,
            scene_texels: args.max_scene_texels,
        },
        margins: args.margins.then_some(args.margin_threshold),
    };
    job::run(&job)?;
    Ok(())
}

/// A threshold or tolerance: any number but NaN (which no comparison could fail or pass).
fn parse_threshold(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_nan() => Err(format!("{s:?}: NaN is not a threshold")),
        Ok(v) => Ok(v),
        Err(_) => Err(format!("{s:?}: expected a number")),
    }
}

fn compare_command(args: &CompareArgs) -> anyhow::Result<ExitCode> {
    let outputs: Vec<&Path> = args
        .diff
        .iter()
        .chain(&args.json)
        .map(PathBuf::as_path)
        .collect();
    atomic::refuse_overwrites(&outputs, &[&args.test, &args.reference])?;
    let (test, test_window, test_full) = output::read_exr_window(&args.test)?;
    let (reference, ref_window, ref_full) = output::read_exr_window(&args.reference)?;
    let placed = |image, window, full| compare::Placed {
        image,
        window,
        full,
    };
    let names = || format!("{} vs {}", args.test.display(), args.reference.display());
    let test_whole = test.clone();
    let (test, reference, common) = compare::overlap(
        placed(&test, test_window, test_full),
        placed(&reference, ref_window, ref_full),
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", names()))?;
    let tolerance = Tolerance {
        abs: args.tolerance_abs,
        rel: args.tolerance_rel,
    };
    let excluded = match args.trust_margin {
        None => None,
        Some(trust) => {
            let Some(map) = output::read_exr_channel(&args.reference, output::MARGIN_CHANNEL)?
            else {
                bail!(
                    "--trust-margin: {} has no {:?} channel; render the reference with \
                     `refray render --margins`",
                    args.reference.display(),
                    output::MARGIN_CHANNEL
                );
            };
            let map = refray::render::Image {
                width: ref_window.width,
                height: ref_window.height,
                pixels: map.into_iter().map(glam::Vec3::splat).collect(),
            };
            let (_, map, _) = compare::overlap(
                placed(&test_whole, test_window, test_full),
                placed(&map, ref_window, ref_full),
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", names()))?;
            Some(
                map.pixels
                    .iter()
                    .map(|m| f64::from(m.x) < trust)
                    .collect::<Vec<bool>>(),
            )
        }
    };
    let mut m = compare::compare_except(&test, &reference, tolerance, excluded.as_deref())
        .map_err(|e| anyhow::anyhow!("{}: {e}", names()))?;
    // Locations in display coordinates.
    m.max_abs_at = (m.max_abs_at.0 + common.x, m.max_abs_at.1 + common.y);
    let checks = [
        ("rel_mse", m.rel_mse, args.max_rel_mse, true),
        ("rmse", m.rmse, args.max_rmse, true),
        ("mae", m.mae, args.max_mae, true),
        ("max_abs", m.max_abs, args.max_abs, true),
        (
            "fraction_over",
            m.fraction_over,
            args.max_fraction_over,
            true,
        ),
        ("psnr", m.psnr, args.min_psnr, false),
    ];
    let given = checks.iter().filter(|c| c.2.is_some()).count();
    let failed: Vec<String> = checks
        .iter()
        .filter_map(|&(name, value, limit, is_max)| {
            let limit = limit?;
            let bad = if is_max { value > limit } else { value < limit };
            bad.then(|| {
                format!(
                    "{name} = {value:.6e} {} {limit:e}",
                    if is_max { ">" } else { "<" }
                )
            })
        })
        .collect();
    let whole = (common.width, common.height) == test_full;
    if !whole {
        refray::outln!(
            "compared the {}×{} pixels at ({}, {}) that both images cover, of {}×{}",
            common.width,
            common.height,
            common.x,
            common.y,
            test_full.0,
            test_full.1
        );
    }
    refray::outln!(
        "mae {:.6e}  rmse {:.6e}  rel_mse {:.6e}  psnr {:.2} dB  max_abs {:.6e} at ({}, {})  \
         over tolerance {} px ({:.4}%)",
        m.mae,
        m.rmse,
        m.rel_mse,
        m.psnr,
        m.max_abs,
        m.max_abs_at.0,
        m.max_abs_at.1,
        m.pixels_over,
        100.0 * m.fraction_over
    );
    if let Some(trust) = args.trust_margin {
        refray::outln!(
            "left out {} px whose reference margin is below {trust:e} (cyan in the diff image); \
             the metrics and the verdict are over the other {} px",
            m.excluded,
            u64::from(common.width) * u64::from(common.height) - m.excluded
        );
    }
    let verdict = match (given, failed.is_empty()) {
        (0, _) => Verdict::None,
        (_, true) => Verdict::Pass,
        (_, false) => Verdict::Fail,
    };
    if let Some(diff) = &args.diff {
        // The ramp tops out at the --max-abs threshold if one above 0 is given, else at the
        // largest error (and every difference shows when that is 0).
        let scale = args.max_abs.filter(|s| *s > 0.0).unwrap_or(m.max_abs);
        let bytes = output::encode_png(&compare::difference_image_except(
            &test,
            &reference,
            scale,
            excluded.as_deref(),
        ))?;
        atomic::write_file(diff, &bytes)?;
    }
    if let Some(json) = &args.json {
        let v = serde_json::json!({
            "test": args.test.display().to_string(),
            "reference": args.reference.display().to_string(),
            "compared_window": common,
            "trust_margin": args.trust_margin,
            "metrics": m,
            "failed": failed,
            "pass": match verdict { Verdict::None => None, v => Some(v == Verdict::Pass) },
            "verdict": verdict.name(),
        });
        atomic::write_file(json, &output::encode_json(&v)?)?;
    }
    Ok(match verdict {
        Verdict::None => {
            refray::outln!("no verdict: no threshold given (exit code 3)");
            ExitCode::from(EXIT_NO_VERDICT)
        }
        Verdict::Pass => {
            refray::outln!("pass");
            ExitCode::SUCCESS
        }
        Verdict::Fail => {
            refray::outln!("FAIL: {}", failed.join("; "));
            ExitCode::from(1)
        }
    })
}

/// `compare`'s exit code when no threshold was given: metrics only, neither pass nor fail.
const EXIT_NO_VERDICT: u8 = 3;

/// What `compare`'s thresholds say.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Verdict {
    /// No threshold was given.
    None,
    Pass,
    Fail,
}

impl Verdict {
    fn name(self) -> &'static str {
        match self {
            Verdict::None => "none",
            Verdict::Pass => "pass",
            Verdict::Fail => "fail",
        }
    }
}

fn merge_command(args: &MergeArgs) -> anyhow::Result<()> {
    let names = output::OutputNames::new(&args.output)?;
    // Each tile's sidecar beside it, named as a render names it.
    let sidecars: Vec<PathBuf> = args
        .tiles
        .iter()
        .map(|p| p.with_extension("json"))
        .collect();
    let inputs: Vec<&Path> = args
        .tiles
        .iter()
        .chain(&sidecars)
        .map(PathBuf::as_path)
        .collect();
    atomic::refuse_overwrites(&[&names.exr, &names.png, &names.json], &inputs)?;
    let schema = refray::conventions::get().schema_version.render_sidecar;
    let mut tiles = Vec::with_capacity(args.tiles.len());
    let mut maps = Vec::with_capacity(args.tiles.len());
    let mut described = Vec::with_capacity(args.tiles.len());
    for (p, json) in args.tiles.iter().zip(&sidecars) {
        let (image, window, full) = output::read_exr_window(p)?;
        let name = p.display().to_string();
        let sidecar = tile_sidecar(p, json, schema, window, full)?;
        if sidecar.margins.is_some() {
            // A tile's margin map, its two channels placed as its pixels are.
            let channel = |c: &str| -> anyhow::Result<Vec<f32>> {
                output::read_exr_channel(p, c)?.with_context(|| {
                    format!(
                        "{name}: its sidecar describes a margin map, but the EXR has no {c:?} \
                         channel"
                    )
                })
            };
            let (min, low) = (
                channel(output::MARGIN_CHANNEL)?,
                channel(output::LOW_MARGIN_CHANNEL)?,
            );
            maps.push(Tile {
                name: name.clone(),
                image: refray::render::Image {
                    width: image.width,
                    height: image.height,
                    pixels: min
                        .iter()
                        .zip(&low)
                        .map(|(&m, &l)| glam::Vec3::new(m, l, 0.0))
                        .collect(),
                },
                window,
                full,
            });
        }
        tiles.push(Tile {
            name: name.clone(),
            image,
            window,
            full,
        });
        described.push((name, sidecar));
    }
    let image = assemble::merge(&tiles).map_err(anyhow::Error::msg)?;
    let mut sidecar = assemble::merged_sidecar(&described).map_err(anyhow::Error::msg)?;
    // Every tile has a map or none (the sidecars agree on it): the maps merge as the pixels do.
    let map = match &sidecar.margins {
        Some(summary) => {
            let merged = assemble::merge(&maps).map_err(anyhow::Error::msg)?;
            Some(refray::margins::MarginMap {
                width: merged.width,
                height: merged.height,
                threshold: summary.threshold,
                diagonal: summary.diagonal,
                max_abs_coordinate: summary.max_abs_coordinate,
                min: merged.pixels.iter().map(|p| p.x).collect(),
                low_weight: merged.pixels.iter().map(|p| p.y).collect(),
            })
        }
        None => None,
    };
    let exr = output::encode_exr_window_with(
        &image,
        Window {
            x: 0,
            y: 0,
            width: image.width,
            height: image.height,
        },
        (image.width, image.height),
        map.as_ref(),
    )?;
    let png = output::encode_png(&image)?;
    sidecar.output = names.exr.display().to_string();
    sidecar.exr_sha256 = output::sha256_hex(&exr);
    sidecar.png_sha256 = output::sha256_hex(&png);
    let json = output::encode_json(&sidecar)?;
    // One set, as a render's: the EXR, PNG and JSON of an earlier set at -o are all replaced.
    atomic::write_set(&[(&names.exr, &exr), (&names.png, &png), (&names.json, &json)])?;
    refray::errln!(
        "merged {} tiles into {} ({}×{})",
        tiles.len(),
        args.output.display(),
        image.width,
        image.height
    );
    Ok(())
}

/// The sidecar of the tile `exr`, which must be `json`, of this refray's schema, written with
/// this very EXR (its `exr_sha256`), and say the tile's place in its image.
fn tile_sidecar(
    exr: &Path,
    json: &Path,
    schema: u32,
    window: Window,
    full: (u32, u32),
) -> anyhow::Result<output::Sidecar> {
    if !json.exists() {
        anyhow::bail!(
            "{}: no sidecar {} beside it; merge reads each tile's sidecar to check that the \
             tiles are parts of one render (render the tiles with `refray render --crop`)",
            exr.display(),
            json.display()
        );
    }
    let sidecar: output::Sidecar = output::read_versioned_json(json, schema)?;
    let digest = output::file_sha256_hex(exr)?;
    if sidecar.exr_sha256 != digest {
        anyhow::bail!(
            "{}: its SHA-256 is {digest}, but its sidecar {} describes an EXR whose SHA-256 is \
             {}: the two are not of one render",
            exr.display(),
            json.display(),
            refray::scene::error::echo(&sidecar.exr_sha256)
        );
    }
    let whole = Window {
        x: 0,
        y: 0,
        width: full.0,
        height: full.1,
    };
    let said = sidecar.settings.crop.unwrap_or(Window {
        width: sidecar.settings.width,
        height: sidecar.settings.height,
        ..whole
    });
    if (sidecar.settings.width, sidecar.settings.height) != full || said != window {
        anyhow::bail!(
            "{}: the EXR holds the pixels {},{},{},{} of a {}×{} image, but its sidecar {} \
             says {},{},{},{} of {}×{}",
            exr.display(),
            window.x,
            window.y,
            window.width,
            window.height,
            full.0,
            full.1,
            json.display(),
            said.x,
            said.y,
            said.width,
            said.height,
            sidecar.settings.width,
            sidecar.settings.height
        );
    }
    Ok(sidecar)
}
