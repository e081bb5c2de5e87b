//! Procedural geometry and small helpers shared by the tests, benchmarks and examples: a
//! reproducible bumpy torus mesh of any size and a bumpy icosphere (both closed), moving a mesh
//! by a scale and a translation, rays from inside a closed mesh aimed at its vertices and
//! shared edges (where a non-watertight triangle test lets rays escape), the deterministic
//! random numbers all of them draw from, and what the benchmarks share: their rays, a timed
//! tracing pass, the median used to report timings and the load average. (Helpers only
//! the integration tests need, such as proptest strategies, are in `tests/common`.)

use glam::{DVec3, Vec3};

use crate::ray::Ray;
use crate::shape::{Aabb, Primitive, Sphere, Triangle};

/// SplitMix64: a tiny deterministic hash/generator, so generated meshes are identical
/// everywhere.
fn splitmix(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The two triangles (a, b, c) and (a, c, d) of a quad; their shared edge a–c has
/// bit-identical vertices, so the pair is watertight.
#[must_use]
pub fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> [Primitive; 2] {
    [
        Primitive::Triangle(Triangle { p: [a, b, c] }),
        Primitive::Triangle(Triangle { p: [a, c, d] }),
    ]
}

/// A closed bumpy torus (R = 10, r = 3 ± 2.5 % per vertex) of `2·n·m` triangles; vertex (i, j)
/// is shared bit for bit by all the triangles around it.
#[must_use]
pub fn noisy_torus(n: u32, m: u32) -> Vec<Primitive> {
    let vertex = |i: u32, j: u32| {
        let (i, j) = (i % n, j % m);
        let noise =
            (splitmix(u64::from(i) << 32 | u64::from(j)) >> 40) as f32 / (1u64 << 24) as f32;
        let r = 3.0 * (1.0 + 0.05 * (noise - 0.5));
        let (u, v) = (
            i as f32 / n as f32 * std::f32::consts::TAU,
            j as f32 / m as f32 * std::f32::consts::TAU,
        );
        Vec3::new(
            (10.0 + r * v.cos()) * u.cos(),
            r * v.sin(),
            (10.0 + r * v.cos()) * u.sin(),
        )
    };
    let mut prims = Vec::with_capacity((2 * n * m) as usize);
    for i in 0..n {
        for j in 0..m {
            prims.extend(quad(
                vertex(i, j),
                vertex(i, j + 1),
                vertex(i + 1, j + 1),
                vertex(i + 1, j),
            ));
        }
    }
    prims
}

/// Floats where bit-level float code breaks first: signed zeros, the smallest subnormal and
/// normal, ±1, the largest finite, infinities, NaNs of both signs (the default ones and those
/// with every payload bit set) and a signalling NaN.
pub const SPECIAL_F32: [f32; 17] = [
    0.0,
    -0.0,
    f32::MIN_POSITIVE,
    -f32::MIN_POSITIVE,
    f32::from_bits(1),
    -f32::from_bits(1),
    1.0,
    -1.0,
    f32::MAX,
    f32::MIN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    -f32::NAN,
    f32::from_bits(0x7fff_ffff),
    f32::from_bits(0xffff_ffff),
    f32::from_bits(0x7f80_0001),
];

/// A deterministic stream of random numbers (SplitMix64), identical on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(splitmix(seed))
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        splitmix(self.0)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[0, 1)` with 24 random bits: every value exact in f32.
    pub fn next_f32(&mut self) -> f32 {
        const BITS: u32 = f32::MANTISSA_DIGITS;
        (self.next_u64() >> (64 - BITS)) as f32 / (1u64 << BITS) as f32
    }

    /// Uniform in `[lo, hi)`, in f32.
    pub fn range_f32(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next_f32()
    }

    /// Uniform in `0..n` (`n > 0`; the modulo bias is below 2⁻³² for the sizes used here).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// `exp(uniform(ln lo, ln hi))`: every decade between `lo` and `hi` equally likely.
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + self.next_f64() * (hi.ln() - lo.ln())).exp()
    }

    /// A uniform point of the box `b`, in f32.
    pub fn in_box(&mut self, b: &Aabb) -> Vec3 {
        Vec3::new(
            self.range_f32(b.min.x, b.max.x),
            self.range_f32(b.min.y, b.max.y),
            self.range_f32(b.min.z, b.max.z),
        )
    }

    /// A uniformly distributed unit vector.
    pub fn unit_vector(&mut self) -> DVec3 {
        let z = 2.0 * self.next_f64() - 1.0;
        let phi = std::f64::consts::TAU * self.next_f64();
        unit_vector_at(z, phi)
    }
}

/// The unit vector at height `z` ∈ [−1, 1] and azimuth `phi`: uniform on the sphere for `z`
/// and `phi` uniform (Archimedes' hat-box theorem).
#[must_use]
pub fn unit_vector_at(z: f64, phi: f64) -> DVec3 {
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// An icosphere of unit radius: the icosahedron with each triangle split `levels` times,
/// vertices projected onto the sphere. Returns the shared vertices and index triples,
/// `20·4^levels` faces.
#[must_use]
pub fn icosphere(levels: u32) -> (Vec<DVec3>, Vec<[usize; 3]>) {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<DVec3> = [
        (-1.0, g, 0.0),
        (1.0, g, 0.0),
        (-1.0, -g, 0.0),
        (1.0, -g, 0.0),
        (0.0, -1.0, g),
        (0.0, 1.0, g),
        (0.0, -1.0, -g),
        (0.0, 1.0, -g),
        (g, 0.0, -1.0),
        (g, 0.0, 1.0),
        (-g, 0.0, -1.0),
        (-g, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut midpoints = std::collections::HashMap::new();
        let mut mid = |a: usize, b: usize, verts: &mut Vec<DVec3>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                verts.push((verts[a] + verts[b]).normalize());
                verts.len() - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let (ab, bc, ca) = (
                mid(a, b, &mut verts),
                mid(b, c, &mut verts),
                mid(c, a, &mut verts),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    (verts, faces)
}

/// A closed bumpy icosphere of radius 1 ± 2.5 % per vertex: [`icosphere`] with each vertex
/// moved along its radius, `20·4^subdivisions` triangles. Every vertex is computed once and
/// shared bit for bit by the triangles around it.
#[must_use]
pub fn noisy_icosphere(subdivisions: u32) -> Vec<Primitive> {
    let (verts, faces) = icosphere(subdivisions);
    let points: Vec<Vec3> = verts
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let noise = (splitmix(i as u64) >> 40) as f64 / (1u64 << 24) as f64;
            (*v * (1.0 + 0.05 * (noise - 0.5))).as_vec3()
        })
        .collect();
    faces
        .iter()
        .map(|f| {
            Primitive::Triangle(Triangle {
                p: f.map(|i| points[i]),
            })
        })
        .collect()
}

/// A uniform scale about the origin followed by a translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub scale: f64,
    pub translation: DVec3,
}

impl Placement {
    /// The local point `p` moved, in f64.
    #[must_use]
    pub fn apply(self, p: DVec3) -> DVec3 {
        p * self.scale + self.translation
    }
}

/// Every vertex moved by `place` in f64 and rounded once to f32, so vertices that were shared
/// bit for bit still are. Spheres are moved the same way.
#[must_use]
pub fn transformed(prims: &[Primitive], place: Placement) -> Vec<Primitive> {
    let scale = place.scale;
    let map = |p: Vec3| place.apply(p.as_dvec3()).as_vec3();
    let sphere = |s: Sphere| Sphere {
        center: map(s.center),
        radius: (f64::from(s.radius) * scale) as f32,
    };
    // Disks and cylinders: the placement composed with their frame, in f64.
    let frame = |m: &glam::DAffine3| {
        glam::DAffine3 {
            matrix3: glam::DMat3::from_diagonal(DVec3::splat(scale)),
            translation: place.translation,
        } * *m
    };
    prims
        .iter()
        .map(|prim| match prim {
            Primitive::Triangle(t) => Primitive::Triangle(Triangle { p: t.p.map(map) }),
            Primitive::Sphere(s) => Primitive::Sphere(sphere(*s)),
            Primitive::Disk(d) => Primitive::Disk(Box::new(
                crate::shape::Disk::new(frame(d.frame.world_from_object()))
                    .expect("a placed disk stays well conditioned"),
            )),
            Primitive::Cylinder(c) => Primitive::Cylinder(Box::new(
                crate::shape::Cylinder::new(frame(c.frame.world_from_object()))
                    .expect("a placed cylinder stays well conditioned"),
            )),
        })
        .collect()
}

/// Where a probe ray from inside a closed mesh is aimed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Aim {
    /// A uniformly random direction.
    Uniform,
    /// Exactly at a vertex of the mesh (as rounded to f32 in world space).
    Vertex,
    /// At a random point of a triangle edge (every edge of a closed mesh is shared).
    Edge,
}

/// A closed mesh to shoot probe rays from: its triangles in local coordinates and how to pick a
/// point strictly inside it near a given surface point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClosedMesh {
    /// [`noisy_torus`]`(n, m)`: origins within 0.4·r of the tube's core circle, near the target.
    Torus { n: u32, m: u32 },
    /// [`noisy_icosphere`]`(subdivisions)`: origins within 0.5 of the centre.
    Icosphere { subdivisions: u32 },
}

impl ClosedMesh {
    #[must_use]
    pub fn triangles(self) -> Vec<Primitive> {
        match self {
            Self::Torus { n, m } => noisy_torus(n, m),
            Self::Icosphere { subdivisions } => noisy_icosphere(subdivisions),
        }
    }

    /// A local point strictly inside the mesh, near the local surface point `near` for the
    /// torus (so that a ray from it to `near` stays within the tube).
    fn interior(self, near: DVec3, rng: &mut Rng) -> DVec3 {
        let ball = |rng: &mut Rng, radius: f64| rng.unit_vector() * radius * rng.next_f64().cbrt();
        match self {
            Self::Torus { .. } => {
                let (x, z) = (near.x, near.z);
                let len = x.hypot(z).max(1e-9);
                DVec3::new(10.0 * x / len, 0.0, 10.0 * z / len) + ball(rng, 0.4 * 3.0 * 0.975)
            }
            Self::Icosphere { .. } => ball(rng, 0.5),
        }
    }
}

/// `count` rays from strictly inside `mesh` (moved by `place`, like [`transformed`]), each starting at a point inside the closed surface, so in exact arithmetic
/// every one of them hits it. `local` and `world` are the mesh's triangles before and after the
/// move (as from [`ClosedMesh::triangles`] and [`transformed`]). Deterministic in `seed`.
#[must_use]
pub fn probe_rays(
    mesh: ClosedMesh,
    local: &[Primitive],
    world: &[Primitive],
    place: Placement,
    aim: Aim,
    count: usize,
    seed: u64,
) -> Vec<Ray> {
    let tri = |p: &Primitive| match p {
        Primitive::Triangle(t) => *t,
        _ => panic!("probe_rays takes triangle meshes"),
    };
    let mut rng = Rng::new(seed);
    let mut rays = Vec::with_capacity(count);
    while rays.len() < count {
        let i = rng.below(local.len());
        let (lt, wt) = (tri(&local[i]), tri(&world[i]));
        let k = rng.below(3);
        let f = rng.next_f64();
        let lp = lt.p[k].as_dvec3() * (1.0 - f) + lt.p[(k + 1) % 3].as_dvec3() * f;
        let o = place.apply(mesh.interior(lp, &mut rng)).as_vec3();
        let target = match aim {
            Aim::Vertex => wt.p[k],
            // The edge point in world f32, as a renderer would compute it: within rounding of
            // the edge, on either side.
            Aim::Edge | Aim::Uniform => wt.p[k] + f as f32 * (wt.p[(k + 1) % 3] - wt.p[k]),
        };
        let d = if aim == Aim::Uniform {
            rng.unit_vector().as_vec3()
        } else {
            target - o
        };
        if let Some(d) = d.try_normalize() {
            rays.push(Ray::new(o, d));
        }
    }
    rays
}

/// The median of `v` (the mean of the middle two for an even count); NaN for an empty slice.
#[must_use]
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => v[n / 2],
        _ => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Benchmark rays for a mesh: a 75° pinhole grid of camera rays from `eye` towards `target`
/// interleaved with random rays (origin in the primitives' box, uniform direction), `n` in all.
#[must_use]
pub fn bench_rays(prims: &[Primitive], eye: Vec3, target: Vec3, n: usize) -> Vec<Ray> {
    let b = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
    let mut rng = Rng::new(1);
    let fwd = (target - eye).normalize();
    let right = fwd.cross(Vec3::Y).normalize();
    let up = right.cross(fwd);
    let side = ((n / 2) as f32).sqrt().ceil() as usize;
    let tan = 37.5f32.to_radians().tan();
    (0..n)
        .map(|k| {
            if k % 2 == 0 {
                let k = k / 2;
                let (px, py) =
                    crate::film::cell_centre((k % side) as u32, (k / side) as u32, 0, 0, 1);
                let x = (2.0 * px / side as f32 - 1.0) * tan;
                let y = (1.0 - 2.0 * py / side as f32) * tan;
                Ray::new(eye, (fwd + x * right + y * up).normalize())
            } else {
                Ray::new(rng.in_box(&b), rng.unit_vector().as_vec3())
            }
        })
        .collect()
}

/// Closest-hit Mrays/s of one pass over `rays`, split into `threads` contiguous chunks.
#[must_use]
pub fn trace_rate(accel: &dyn crate::accel::Intersector, rays: &[Ray], threads: usize) -> f64 {
    rate_of(rays, threads, |c| {
        c.iter()
            .filter(|r| accel.intersect(r, f32::INFINITY).is_some())
            .count()
    })
}

/// [`trace_rate`] with the rays traced 64 at a time through
/// [`crate::accel::Intersector::intersect_many`] (the BVH's packets), in the order given.
#[must_use]
pub fn trace_rate_packets(
    accel: &dyn crate::accel::Intersector,
    rays: &[Ray],
    threads: usize,
) -> f64 {
    rate_of(rays, threads, |c| {
        // Coordinate by coordinate, as the query takes them (counted in the time).
        let lanes: crate::ray::RayLanes = c.iter().copied().collect();
        let t_max = [f32::INFINITY; 64];
        let mut out = [None; 64];
        (0..c.len())
            .step_by(64)
            .map(|start| {
                let rays = lanes.slice().range(start..(start + 64).min(c.len()));
                let out = &mut out[..rays.len()];
                accel.intersect_many(rays, &t_max[..rays.len()], out);
                out.iter().filter(|h| h.is_some()).count()
            })
            .sum()
    })
}

/// Mrays/s of `trace` (which returns its hit count) run on `threads` contiguous chunks of
/// `rays` at once.
fn rate_of(rays: &[Ray], threads: usize, trace: impl Fn(&[Ray]) -> usize + Sync) -> f64 {
    let start = std::time::Instant::now();
    let trace = &trace;
    let hits: usize = std::thread::scope(|s| {
        let chunk = rays.len().div_ceil(threads.max(1)).max(1);
        let handles: Vec<_> = rays
            .chunks(chunk)
            .map(|c| s.spawn(move || trace(c)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a tracing thread panicked"))
            .sum()
    });
    std::hint::black_box(hits);
    rays.len() as f64 / start.elapsed().as_secs_f64() / 1e6
}

/// The 1-, 5- and 15-minute load averages, where the system reports them (benchmarks print
/// them, since the machines they run on may be shared).
#[must_use]
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").map_or_else(
        |_| "n/a".to_string(),
        |s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
    )
}

/// A coordinate for [`special_rays`]: mostly an ordinary value of the scene's size around
/// `centre`, else zero (either sign), NaN (either sign), ±∞, or a huge or tiny finite value
/// (1e30 and `f32::MAX` overflow when squared in f32; 1e-30 and subnormals underflow).
fn special_coordinate(rng: &mut Rng, centre: f32, scale: f32) -> f32 {
    const SPECIAL: [f32; 12] = [
        0.0,
        -0.0,
        f32::NAN,
        f32::from_bits(0xffc0_0000), // NaN with the sign bit set
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e30,
        -1e30,
        f32::MAX,
        -f32::MAX,
        1e-30,
        -1e-42, // subnormal
    ];
    if rng.below(3) == 0 {
        SPECIAL[rng.below(SPECIAL.len())]
    } else {
        centre + rng.range_f32(-2.0, 2.0) * scale
    }
}

/// `n` rays with `t_max`, for checking what intersectors answer for special rays: each has
/// one to three coordinates of its origin or direction replaced by a special value (NaN of
/// either sign, ±∞, ±0, huge or tiny; a direction may be all zeros), the others ordinary
/// values of size `scale` around `centre` (directions towards the scene). About a fifth are not
/// finite ([`Ray::is_finite`]); `t_max` is ∞, 1 or a random value.
#[must_use]
pub fn special_rays(rng: &mut Rng, centre: Vec3, scale: f32, n: usize) -> Vec<(Ray, f32)> {
    (0..n)
        .map(|_| {
            let mut o = centre + Vec3::new(2.0, 1.5, 1.0) * scale;
            let target = centre
                + Vec3::new(
                    rng.range_f32(-1.0, 1.0),
                    rng.range_f32(-1.0, 1.0),
                    rng.range_f32(-1.0, 1.0),
                ) * scale;
            let mut d = target - o;
            if rng.below(8) == 0 {
                d = Vec3::ZERO;
            }
            for _ in 0..=rng.below(3) {
                let k = rng.below(6);
                let (v, c) = if k < 3 {
                    (&mut o[k], centre[k])
                } else {
                    (&mut d[k - 3], 0.0)
                };
                *v = special_coordinate(rng, c, scale);
            }
            let t_max = match rng.below(3) {
                0 => f32::INFINITY,
                1 => 1.0,
                _ => rng.range_f32(0.0, 4.0),
            };
            (Ray::new(o, d), t_max)
        })
        .collect()
}

/// Origins farther from the scene than this (in any coordinate) leave it below the resolution
/// of the tests' arithmetic (a 1e-3 cylinder seen from 1e30 away is lost even in f64), so
/// intersectors that take different roads (a box test first, or not) may differ there.
pub const SPECIAL_FAR: f32 = 1e15;

/// Whether an intersector's answers for `rays` (from [`special_rays`]) are the defined ones:
/// for a ray that is not finite, no hit and not blocked; for a finite ray, a hit with `t` in
/// `(0, t_max)` (never NaN) and finite barycentrics, and, unless its origin is beyond
/// [`SPECIAL_FAR`], `reference`'s answer bit for bit (`reference` is brute force or what is
/// checked against it) and blocked exactly when hit. `hits` and `blocked` are the answers to
/// check, `hits[i]` and `blocked[i]` for `rays[i]`.
///
/// # Errors
/// A description of the first wrong answer.
pub fn check_special_answers(
    rays: &[(Ray, f32)],
    reference: &dyn crate::accel::Intersector,
    hits: &[Option<crate::accel::Hit>],
    blocked: &[bool],
) -> Result<(), String> {
    let bits = |h: Option<crate::accel::Hit>| {
        h.map(|h| {
            (
                h.prim,
                h.hit.t.to_bits(),
                h.hit.b1.to_bits(),
                h.hit.b2.to_bits(),
            )
        })
    };
    for (i, &(ray, t_max)) in rays.iter().enumerate() {
        if let Some(h) = hits[i]
            && !(h.hit.t > 0.0 && h.hit.t < t_max && h.hit.b1.is_finite() && h.hit.b2.is_finite())
        {
            return Err(format!("ray {i} {ray:?}, t_max {t_max}: {h:?}"));
        }
        if ray.is_finite() && ray.o.abs().max_element() > SPECIAL_FAR {
            continue;
        }
        let want = if ray.is_finite() {
            let want = reference.intersect(&ray, t_max);
            if let Some(h) = want
                && !(h.hit.t > 0.0 && h.hit.t < t_max)
            {
                return Err(format!(
                    "ray {i} {ray:?}: the reference reports t = {}",
                    h.hit.t
                ));
            }
            want
        } else {
            None
        };
        if bits(hits[i]) != bits(want) {
            return Err(format!(
                "ray {i} {ray:?}, t_max {t_max}: {:?}, expected {want:?}",
                hits[i]
            ));
        }
        if blocked[i] != want.is_some() {
            return Err(format!(
                "ray {i} {ray:?}, t_max {t_max}: blocked {}, expected {}",
                blocked[i],
                want.is_some()
            ));
        }
    }
    Ok(())
}

/// Checks `accel` on `rays` (from [`special_rays`]) with [`check_special_answers`]: one ray
/// at a time, and together through `intersect_many`, `intersect_lanes` and `occluded_many`
/// (in packets, at the current SIMD level, for the BVH).
///
/// # Errors
/// A description of the first wrong answer, and of the query that gave it.
pub fn check_special_rays(
    rays: &[(Ray, f32)],
    accel: &dyn crate::accel::Intersector,
    reference: &dyn crate::accel::Intersector,
) -> Result<(), String> {
    let t_max: Vec<f32> = rays.iter().map(|r| r.1).collect();
    let single: Vec<_> = rays.iter().map(|(r, t)| accel.intersect(r, *t)).collect();
    let single_blocked: Vec<_> = rays.iter().map(|(r, t)| accel.occluded(r, *t)).collect();
    check_special_answers(rays, reference, &single, &single_blocked)
        .map_err(|e| format!("one at a time: {e}"))?;
    let lanes: crate::ray::RayLanes = rays.iter().map(|r| r.0).collect();
    let mut hits = vec![None; rays.len()];
    let mut blocked = vec![true; rays.len()];
    accel.intersect_many(lanes.slice(), &t_max, &mut hits);
    accel.occluded_many(lanes.slice(), &t_max, &mut blocked);
    check_special_answers(rays, reference, &hits, &blocked).map_err(|e| format!("many: {e}"))?;
    let mut out = crate::accel::HitLanes::default();
    out.resize(rays.len());
    out.prim.fill(0);
    accel.intersect_lanes(lanes.slice(), &t_max, &mut out);
    let from_lanes: Vec<_> = (0..rays.len()).map(|i| out.get(i)).collect();
    check_special_answers(rays, reference, &from_lanes, &blocked).map_err(|e| format!("lanes: {e}"))
}

/// The seed every property test (proptest) draws its cases from, so that a run of the suite
/// draws the same cases each time, on every machine; the persisted regressions
/// (`*.proptest-regressions`, committed) run first either way.
pub const PROPTEST_SEED: u64 = 0x7265_6672_6179;

/// The seed of the property tests: [`PROPTEST_SEED`], or the number in the environment
/// variable `PROPTEST_RNG_SEED` (proptest's own name for it) for a search with other cases.
///
/// # Panics
/// If the variable is set but is not a `u64`: a mistyped seed must not silently run the
/// default cases.
#[must_use]
pub fn proptest_seed() -> u64 {
    from_env("PROPTEST_RNG_SEED").unwrap_or(PROPTEST_SEED)
}

/// The number of cases of a property test that asks for `cases`: the number in
/// `PROPTEST_CASES` instead, if set (for a deeper search, with [`proptest_seed`]).
///
/// # Panics
/// As [`proptest_seed`], for a `PROPTEST_CASES` that is not a `u32`.
#[must_use]
pub fn proptest_cases(cases: u32) -> u32 {
    from_env("PROPTEST_CASES").unwrap_or(cases)
}

fn from_env<T: std::str::FromStr>(name: &str) -> Option<T> {
    let value = std::env::var(name).ok()?;
    Some(value.trim().parse().unwrap_or_else(|_| {
        panic!("{name}={value:?} is not a number of the kind it needs (an unsigned integer)")
    }))
}

/// The configuration of refray's own (unit-test) property tests: `cases` cases (or
/// [`proptest_cases`]) drawn from [`proptest_seed`], failures persisted beside the source.
#[cfg(test)]
#[must_use]
pub(crate) fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases: proptest_cases(cases),
        rng_seed: proptest::test_runner::RngSeed::Fixed(proptest_seed()),
        ..proptest::test_runner::Config::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_is_closed_and_sized() {
        let t = noisy_icosphere(2);
        assert_eq!(t.len(), 320);
        assert!(is_closed(&t));
    }

    #[test]
    fn torus_is_closed_and_sized() {
        let t = noisy_torus(8, 6);
        assert_eq!(t.len(), 96);
        assert!(is_closed(&t));
    }

    /// Every edge of a closed mesh is used by exactly two triangles.
    fn is_closed(t: &[Primitive]) -> bool {
        let mut edges = std::collections::HashMap::new();
        for p in t {
            let Primitive::Triangle(tri) = p else {
                unreachable!()
            };
            for k in 0..3 {
                let (a, b) = (
                    tri.p[k].to_array().map(f32::to_bits),
                    tri.p[(k + 1) % 3].to_array().map(f32::to_bits),
                );
                *edges
                    .entry(if a < b { (a, b) } else { (b, a) })
                    .or_insert(0) += 1;
            }
        }
        edges.values().all(|&c| c == 2)
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}
