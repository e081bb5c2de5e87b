//! How long loading a scene takes as it grows: scene files of 2k to 100k spheres (one element
//! per line, and the 20k one also written on a single line), and a 1M-triangle OBJ mesh, each
//! loaded three times; prints the median and the time per element, which stays flat when the
//! loader is linear.
//!
//! `cargo run --release --example loader_bench [ROUNDS]`

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use refray::scene::xml;

const HEADER: &str = r#"<scene version="3.0.0">
    <integrator type="whitted"/>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 60" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="stratified"><integer name="sample_count" value="1"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
    <bsdf type="diffuse" id="white"/>
    <emitter type="point"><point name="position" value="0, 0, 50"/><rgb name="intensity" value="100"/></emitter>
"#;

/// A scene of `n` spheres on a grid, one per line or all on one line.
fn spheres(n: usize, one_line: bool) -> String {
    let mut s = HEADER.to_string();
    let end = if one_line { " " } else { "\n" };
    for i in 0..n {
        let (x, y, z) = (i % 100, (i / 100) % 100, i / 10_000);
        write!(
            s,
            r#"    <shape type="sphere"><point name="center" x="{}" y="{}" z="{}"/><float name="radius" value="0.2"/><ref id="white"/></shape>{end}"#,
            x as f64 * 0.5 - 25.0,
            y as f64 * 0.5 - 25.0,
            -(z as f64)
        )
        .unwrap();
    }
    s + "</scene>\n"
}

/// An OBJ grid of `2·side²` triangles.
fn grid_obj(side: usize) -> String {
    let mut s = String::new();
    for j in 0..=side {
        for i in 0..=side {
            writeln!(
                s,
                "v {} {} 0",
                i as f64 / side as f64,
                j as f64 / side as f64
            )
            .unwrap();
        }
    }
    let v = |i: usize, j: usize| j * (side + 1) + i + 1;
    for j in 0..side {
        for i in 0..side {
            writeln!(s, "f {} {} {}", v(i, j), v(i + 1, j), v(i + 1, j + 1)).unwrap();
            writeln!(s, "f {} {} {}", v(i, j), v(i + 1, j + 1), v(i, j + 1)).unwrap();
        }
    }
    s
}

/// The median of `rounds` loads of `path`, in seconds, and the primitives loaded.
fn time_load(path: &Path, rounds: usize) -> (f64, usize) {
    let mut times = Vec::new();
    let mut primitives = 0;
    for _ in 0..rounds {
        let t = Instant::now();
        let scene = xml::load_file(path, &[]).expect("the benchmark scene loads");
        times.push(t.elapsed().as_secs_f64());
        primitives = scene.primitives.len();
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], primitives)
}

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .map_or(3, |s| s.parse().expect("ROUNDS is a number"));
    let dir = std::env::temp_dir().join(format!("refray-loader-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();

    println!("scene                          bytes   primitives  median s  µs/primitive");
    let mut cases: Vec<(String, String)> = [2_000, 10_000, 20_000, 100_000]
        .into_iter()
        .map(|n| (format!("{n} spheres"), spheres(n, false)))
        .collect();
    cases.push(("20000 spheres, one line".into(), spheres(20_000, true)));
    let side = 708; // 2·708² ≈ 1.0 M triangles
    std::fs::write(dir.join("grid.obj"), grid_obj(side)).unwrap();
    cases.push((
        format!("OBJ, {} triangles", 2 * side * side),
        HEADER.to_string()
            + r#"    <shape type="obj"><string name="filename" value="grid.obj"/><ref id="white"/></shape>
</scene>
"#,
    ));
    for (name, text) in cases {
        let path = dir.join("scene.xml");
        std::fs::write(&path, &text).unwrap();
        let (seconds, primitives) = time_load(&path, rounds);
        println!(
            "{name:<28} {:>9} {primitives:>12} {seconds:>9.3} {:>13.2}",
            text.len(),
            seconds * 1e6 / primitives as f64
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
