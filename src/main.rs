//! The `refray` command line: render a Mitsuba 3 XML scene to EXR + PNG + JSON.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};

use refray::accel::{self, AccelKind};
use refray::output;
use refray::render::{self, RenderSettings};
use refray::scene::xml;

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
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// The scene file (Mitsuba 3 XML, the subset in the README).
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
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => render_command(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn parse_defines(defs: &[String]) -> anyhow::Result<Vec<(String, String)>> {
    defs.iter()
        .map(|d| match d.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => bail!("-D {d:?}: expected NAME=VALUE"),
        })
        .collect()
}

fn render_command(args: &RenderArgs) -> anyhow::Result<()> {
    let defines = parse_defines(&args.define)?;
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let t_load = Instant::now();
    let scene = xml::load_file(&args.scene, &defines)?;
    let load_seconds = t_load.elapsed().as_secs_f64();

    let mut notes = scene.notes.clone();
    let samples_per_axis = match args.spp {
        Some(0) => bail!("--spp must be at least 1"),
        Some(spp) => {
            let n = xml::samples_per_axis(spp);
            if n * n != spp {
                notes.push(format!("--spp {spp} rounded up to {} = {n}×{n}", n * n));
            }
            n
        }
        None => scene.samples_per_axis,
    };
    if !args.quiet {
        for note in &notes {
            eprintln!("note: {note}");
        }
    }

    let out = match &args.output {
        Some(p) => p.clone(),
        None => PathBuf::from(
            args.scene
                .file_stem()
                .context("scene path has no file name")?,
        )
        .with_extension("exr"),
    };
    if out.extension().is_none_or(|e| e != "exr") {
        bail!("{}: the output must be an .exr file", out.display());
    }

    let t_build = Instant::now();
    let accel = accel::build(args.accel, &scene.primitives)?;
    let build_seconds = t_build.elapsed().as_secs_f64();

    let settings = RenderSettings {
        samples_per_axis,
        threads: args.threads,
        progress: !args.quiet,
        window: None,
    };
    let (image, stats) = render::render(&scene, accel.as_ref(), &settings)?;

    output::write_exr(&out, &image)?;
    let png = out.with_extension("png");
    output::write_png(&png, &image)?;
    let json = out.with_extension("json");
    let sidecar = serde_json::json!({
        "scene": args.scene.display().to_string(),
        "output": out.display().to_string(),
        "refray_version": env!("CARGO_PKG_VERSION"),
        "settings": {
            "width": image.width,
            "height": image.height,
            "samples_per_axis": samples_per_axis,
            "spp": samples_per_axis * samples_per_axis,
            "max_depth": scene.max_depth,
            "accel": args.accel,
            "threads": stats.threads,
            "defines": defines.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>(),
        },
        "primitives": scene.primitives.len(),
        "notes": notes,
        "load_seconds": load_seconds,
        "build_seconds": build_seconds,
        "stats": stats,
    });
    output::write_json(&json, &sidecar)?;

    if !args.quiet {
        print_summary(&out, &png, &json, &image, samples_per_axis, &stats);
    }
    Ok(())
}

fn print_summary(
    out: &Path,
    png: &Path,
    json: &Path,
    image: &render::Image,
    n: u32,
    stats: &render::RenderStats,
) {
    let r = &stats.rays;
    let m = |v: u64| v as f64 / 1e6;
    eprintln!(
        "rendered {}×{} at {} spp ({n}×{n}) in {:.2} s on {} threads: {:.2} M rays \
         (camera {:.2} M, specular {:.2} M, shadow {:.2} M), {:.1} Mrays/s",
        image.width,
        image.height,
        n * n,
        stats.render_seconds,
        stats.threads,
        m(r.total()),
        m(r.camera),
        m(r.specular),
        m(r.shadow),
        stats.mrays_per_second
    );
    eprintln!(
        "wrote {}, {}, {}",
        out.display(),
        png.display(),
        json.display()
    );
}
