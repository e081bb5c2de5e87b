//! Decision margins: how close each camera sample's path tree came to deciding something the
//! other way, and the per-pixel map a reference ships with (`render --margins`,
//! `docs/design.md` §6).
//!
//! A render makes discrete decisions whose outcome jumps the radiance: which primitive a ray
//! hits first (or none), whether a shadow ray is blocked, which side of a surface a ray
//! arrives from, total internal reflection or refraction, a normal map's flip and gates, inside
//! or outside a hard-edged spot cone or a projector's frustum, which texel a `nearest` lookup
//! takes or which square of a checkerboard. Rounding decides those that lie close to their boundary, so a
//! correct renderer may take the other branch there. The **margin** of a decision is the
//! smallest relative perturbation `ρ` of the scene that can flip it: moving the ray's origin and
//! each surface or light involved by `ρ·D` (`D` the diagonal of the scene's bounding box), to
//! first order along the path. It is dimensionless, the same under scaling and translation, and
//! means the same thing to a renderer that did not compute it: a renderer whose positions,
//! offsets and hit points err by `δ` relative to `D` may disagree with refray only where the
//! margin is below a few `δ`.
//!
//! Each decision's distance to its boundary is a length `L` at the decision, measured on the
//! exact (f64) line of the ray refray traced; its margin is `L / g`, where `g` is how far the
//! perturbation moves the ray there: `D` for the ray's origin plus `D` for the surface, grown
//! by every curved surface the path met before (a sphere of radius `r` seen at cosine `c` turns a
//! reflected ray by `2·δ/(r c)` for a lateral shift `δ`), tracked along the path as a lateral
//! and an angular sensitivity. Angular decisions (side, critical angle, spot cone) divide their
//! angle from the boundary by the angular sensitivity of the ray there. A sample's margin is
//! the smallest over its path tree; margins at or above [`CAP`] are reported as `CAP`.
//!
//! Nothing here changes a decision: the path tree is traced by the integrator's one-ray-at-a-
//! time code ([`Whitted::camera_radiance_observed`]) with an observer, and the image is the
//! render's, bit for bit.

use glam::{DVec3, Vec3};

use crate::accel::Hit;
use crate::bsdf::{Scatter, SpecularLobe};
use crate::film::{Window, cell_centre_at};
use crate::integrator::{Observer, RayCounts, Robust, Whitted};
use crate::ray::Ray;
use crate::scene::{Interaction, Scene};
use crate::shape::{Aabb, Primitive};

/// Margins at or above this are reported as it: past it no decision is near.
pub const CAP: f64 = 1e-3;

/// The threshold below which a sample counts as near a decision in the map's second channel,
/// unless the user gives another (`render --margins-threshold`).
pub const DEFAULT_THRESHOLD: f64 = 1e-5;

/// Decisions on a sub-path that carries less than this share of its camera sample's radiance
/// (the product of its lobes' weights, largest channel) are left out: flipping one changes the
/// sample by at most this share of the radiance on the other side.
pub const MIN_WEIGHT: f64 = 1e-3;

/// The smallest cosine a footprint is divided by (a ray exactly tangent to a surface).
const MIN_COS: f64 = 1e-9;

/// The primitives near a ray: a binary tree of their boxes, queried with a reach.
struct Proximity {
    /// Nodes: box and either two children or a range of `order`.
    nodes: Vec<Node>,
    order: Vec<u32>,
}

struct Node {
    min: DVec3,
    max: DVec3,
    /// Leaf: `count > 0`, primitives `order[first..first + count]`; else children
    /// `first` and `first + 1`.
    first: u32,
    count: u32,
}

const LEAF: usize = 4;

impl Proximity {
    fn new(bounds: &[Aabb]) -> Self {
        let mut order: Vec<u32> = (0..bounds.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * bounds.len() / LEAF + 1);
        if !bounds.is_empty() {
            nodes.push(Node {
                min: DVec3::ZERO,
                max: DVec3::ZERO,
                first: 0,
                count: 0,
            });
            Self::build(bounds, &mut order, 0, 0, &mut nodes);
        }
        Self { nodes, order }
    }

    fn build(bounds: &[Aabb], order: &mut [u32], offset: u32, node: usize, nodes: &mut Vec<Node>) {
        let (mut min, mut max) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        let (mut cmin, mut cmax) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for &i in order.iter() {
            let b = &bounds[i as usize];
            min = min.min(b.min.as_dvec3());
            max = max.max(b.max.as_dvec3());
            let c = (b.min.as_dvec3() + b.max.as_dvec3()) * 0.5;
            cmin = cmin.min(c);
            cmax = cmax.max(c);
        }
        nodes[node].min = min;
        nodes[node].max = max;
        let extent = cmax - cmin;
        if order.len() <= LEAF
            || extent.max_element().partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        {
            nodes[node].first = offset;
            nodes[node].count = order.len() as u32;
            return;
        }
        let axis = extent.max_position();
        let key = |i: &u32| {
            let b = &bounds[*i as usize];
            f64::from(b.min[axis]) + f64::from(b.max[axis])
        };
        let mid = order.len() / 2;
        order.select_nth_unstable_by(mid, |a, b| key(a).total_cmp(&key(b)));
        let first = nodes.len();
        for _ in 0..2 {
            nodes.push(Node {
                min: DVec3::ZERO,
                max: DVec3::ZERO,
                first: 0,
                count: 0,
            });
        }
        nodes[node].first = first as u32;
        let (lo, hi) = order.split_at_mut(mid);
        Self::build(bounds, lo, offset, first, nodes);
        Self::build(bounds, hi, offset + mid as u32, first + 1, nodes);
    }

    /// Calls `visit` with every primitive whose box, grown by `reach` on every side, the
    /// segment `o + t·d`, `t ∈ [0, t_end]`, meets (and perhaps a few more).
    fn near(&self, o: DVec3, d: DVec3, t_end: f64, reach: f64, mut visit: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = d.recip();
        // The tree is balanced: its depth is below 64 for any primitive count.
        let mut stack = [0usize; 128];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let k = stack[top];
            let node = &self.nodes[k];
            if !segment_meets_box(o, d, inv, t_end, node.min - reach, node.max + reach) {
                continue;
            }
            if node.count > 0 {
                let range = node.first as usize..(node.first + node.count) as usize;
                for &p in &self.order[range] {
                    visit(p);
                }
            } else {
                stack[top] = node.first as usize;
                stack[top + 1] = node.first as usize + 1;
                top += 2;
            }
        }
    }
}

/// Whether `o + t·d`, `t ∈ [0, t_end]`, meets the box (slabs the ray lies in count as met
/// when the origin is inside them).
fn segment_meets_box(o: DVec3, d: DVec3, inv: DVec3, t_end: f64, min: DVec3, max: DVec3) -> bool {
    let (mut t0, mut t1) = (0.0f64, t_end);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < min[a] || o[a] > max[a] {
                return false;
            }
            continue;
        }
        let (mut n, mut f) = ((min[a] - o[a]) * inv[a], (max[a] - o[a]) * inv[a]);
        if n > f {
            std::mem::swap(&mut n, &mut f);
        }
        t0 = t0.max(n);
        t1 = t1.min(f);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// The exact line of a ray, in f64: `o + t·d` with the ray's own (unnormalised) `d`.
#[derive(Clone, Copy)]
struct Line {
    o: DVec3,
    d: DVec3,
    /// `|d|` and `d/|d|`.
    len: f64,
    dir: DVec3,
    /// Two unit vectors completing `dir` to an orthonormal frame: the plane the ray is
    /// displaced in.
    u: DVec3,
    v: DVec3,
}

impl Line {
    fn new(ray: &Ray) -> Option<Self> {
        let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
        let len = d.length();
        if !(len > 0.0 && len.is_finite() && o.is_finite()) {
            return None;
        }
        let dir = d / len;
        let (u, v) = crate::ray::coordinate_system(dir);
        Some(Self {
            o,
            d,
            len,
            dir,
            u,
            v,
        })
    }

    /// `q` in the plane across the ray through its origin: `(u, v)` coordinates of the lateral
    /// offset from the line.
    fn across(&self, q: DVec3) -> (f64, f64) {
        let r = q - self.o;
        (r.dot(self.u), r.dot(self.v))
    }
}

/// Distance from the origin of the plane to the segment `a`–`b`.
fn origin_to_segment(a: (f64, f64), b: (f64, f64)) -> f64 {
    let (ex, ey) = (b.0 - a.0, b.1 - a.1);
    let len2 = ex * ex + ey * ey;
    let s = if len2 > 0.0 {
        (-(a.0 * ex + a.1 * ey) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (x, y) = (a.0 + s * ex, a.1 + s * ey);
    (x * x + y * y).sqrt()
}

/// Where a line meets a primitive, as far as the margins need it.
struct Crossing {
    /// Whether the exact line passes through the primitive (at `t`).
    inside: bool,
    /// The line's parameter there (for a miss, at its closest approach).
    t: f64,
    /// How far the line must move sideways to pass the primitive's boundary.
    lateral: f64,
    /// `|cos|` between the line and the surface normal at `t`: a shift of the surface along
    /// its normal by `δ` moves the crossing by `δ / cos` along the line.
    cos: f64,
    /// The crossing beyond the first, where the line passes through twice (spheres, cylinders).
    second: Option<(f64, f64)>,
}

/// The exact crossing of `line` with `prim` (the nearest in front of `t_from`, for curved
/// primitives met twice).
fn crossing(line: &Line, prim: &Primitive, seamless: [bool; 3]) -> Option<Crossing> {
    match prim {
        Primitive::Triangle(tri) => {
            let p = tri.p.map(|q| q.as_dvec3());
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            let nl = n.length();
            if nl.is_nan() || nl <= 0.0 {
                return None;
            }
            let n = n / nl;
            let q = p.map(|q| line.across(q));
            let edge = |a: (f64, f64), b: (f64, f64)| a.0 * b.1 - a.1 * b.0;
            let (e0, e1, e2) = (edge(q[1], q[2]), edge(q[2], q[0]), edge(q[0], q[1]));
            let inside =
                (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
            // Edge k runs from corner k to corner k + 1; a seamless one is no boundary.
            let mut lateral = f64::INFINITY;
            for k in 0..3 {
                if !seamless[k] {
                    lateral = lateral.min(origin_to_segment(q[k], q[(k + 1) % 3]));
                }
            }
            let cos = n.dot(line.dir).abs();
            let denom = n.dot(line.d);
            let t = if denom != 0.0 {
                n.dot(p[0] - line.o) / denom
            } else {
                // Edge-on: the closest approach of its centroid.
                ((p[0] + p[1] + p[2]) / 3.0 - line.o).dot(line.dir) / line.len
            };
            Some(Crossing {
                inside: inside && denom != 0.0,
                t,
                lateral,
                cos,
                second: None,
            })
        }
        Primitive::Sphere(s) => {
            let (c, r) = (s.center.as_dvec3(), f64::from(s.radius));
            let tc = (c - line.o).dot(line.dir);
            let closest = line.o + line.dir * tc;
            let dist = (c - closest).length();
            let lateral = (dist - r).abs();
            if dist >= r {
                return Some(Crossing {
                    inside: false,
                    t: tc / line.len,
                    lateral,
                    cos: 0.0,
                    second: None,
                });
            }
            let half = (r * r - dist * dist).sqrt();
            let cos = half / r;
            Some(Crossing {
                inside: true,
                t: (tc - half) / line.len,
                lateral,
                cos,
                second: Some(((tc + half) / line.len, cos)),
            })
        }
        Primitive::Disk(disk) => {
            let frame = disk.frame.world_from_object();
            let inv = frame.inverse();
            let (o, d) = (inv.transform_point3(line.o), inv.transform_vector3(line.d));
            let scale = frame
                .matrix3
                .x_axis
                .length()
                .min(frame.matrix3.y_axis.length());
            let n = (frame.matrix3.inverse().transpose() * DVec3::Z).normalize();
            let cos = n.dot(line.dir).abs();
            if d.z == 0.0 {
                return None;
            }
            let t = -o.z / d.z;
            let rho = (o + d * t).truncate().length();
            Some(Crossing {
                inside: rho <= 1.0,
                t,
                lateral: (rho - 1.0).abs() * scale * cos,
                cos,
                second: None,
            })
        }
        Primitive::Cylinder(cyl) => {
            let frame = cyl.frame.world_from_object();
            let inv = frame.inverse();
            let (o, d) = (inv.transform_point3(line.o), inv.transform_vector3(line.d));
            let m = frame.matrix3;
            let scale = m
                .x_axis
                .length()
                .min(m.y_axis.length())
                .min(m.z_axis.length());
            let (oxy, dxy) = (o.truncate(), d.truncate());
            let a = dxy.length_squared();
            if a.is_nan() || a <= 0.0 {
                return None;
            }
            let tc = -oxy.dot(dxy) / a;
            let dist = (oxy + dxy * tc).length();
            let ring = (dist - 1.0).abs();
            if dist >= 1.0 {
                return Some(Crossing {
                    inside: false,
                    t: tc,
                    lateral: ring * scale,
                    cos: 0.0,
                    second: None,
                });
            }
            let half = ((1.0 - dist * dist) / a).sqrt();
            let root = |t: f64| {
                let z = o.z + d.z * t;
                let edge = z.min(1.0 - z);
                let p = oxy + dxy * t;
                let nw = (m.inverse().transpose() * p.extend(0.0)).normalize();
                (t, edge, nw.dot(line.dir).abs())
            };
            let (r0, r1) = (root(tc - half), root(tc + half));
            let mut roots = [r0, r1].into_iter().filter(|r| r.1 >= 0.0);
            let first = roots.next();
            let second = roots.next();
            let lateral = (ring.min(r0.1.abs()).min(r1.1.abs())) * scale;
            Some(match first {
                Some((t, _, cos)) => Crossing {
                    inside: true,
                    t,
                    lateral,
                    cos,
                    second: second.map(|(t, _, cos)| (t, cos)),
                },
                None => Crossing {
                    inside: false,
                    t: tc,
                    lateral,
                    cos: 0.0,
                    second: None,
                },
            })
        }
    }
}

/// How a perturbation of the scene moves a ray: `lateral + angular·s` at distance `s` along
/// it, per unit `ρ` (world lengths), the surfaces it meets moving by `D` on their own.
#[derive(Clone, Copy, Debug)]
struct Sensitivity {
    lateral: f64,
    angular: f64,
}

/// Per-vertex facts the next lobe's sensitivity is made from.
#[derive(Clone, Copy, Debug)]
struct VertexState {
    /// The sensitivity of the ray arriving there, evaluated at the vertex (the surface's own
    /// displacement included).
    lateral: f64,
    angular: f64,
    /// `|cos|` of the arriving ray with the shading normal, and that normal's angular
    /// uncertainty per unit `ρ`.
    cos_in: f64,
    normal: f64,
    /// The ratio of indices of refraction across the surface (1 where nothing refracts).
    eta_ti: f64,
    prim: u32,
    /// Whether the ray arrived on the geometric normal's side.
    front: bool,
}

/// The observer that measures one camera sample's margin.
struct SampleMargin<'a> {
    margins: &'a Margins<'a>,
    /// The sensitivity of each ray on the current path, the primitive it leaves, and the
    /// path's weight so far (largest channel).
    path: Vec<(Sensitivity, Option<u32>, f64)>,
    /// The vertex each `path` entry hit, for the lobes entered from it.
    vertices: Vec<VertexState>,
    min: f64,
    /// Every decision with its margin, when asked for ([`Margins::decisions`]).
    log: Option<Vec<Decision>>,
}

/// One decision of a path tree and its margin ([`Margins::decisions`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// What was decided: `hit` (a ray's nearest hit or miss), `shadow`, `side` (geometric
    /// normal), `shading side`, `critical angle`, `light edge`.
    pub kind: &'static str,
    /// Specular bounces before it.
    pub depth: usize,
    pub margin: f64,
    /// The share of the sample's radiance its sub-path carries (largest channel).
    pub weight: f64,
}

impl SampleMargin<'_> {
    fn note(&mut self, kind: &'static str, m: f64) {
        let m = m.max(0.0);
        let weight = self.weight();
        if let Some(log) = &mut self.log {
            log.push(Decision {
                kind,
                depth: self.path.len() - 1,
                margin: m.min(CAP),
                weight,
            });
        }
        if m < self.min && weight >= MIN_WEIGHT {
            self.min = m;
        }
    }

    fn weight(&self) -> f64 {
        self.path.last().map_or(1.0, |p| p.2)
    }

    fn current(&self) -> (Sensitivity, Option<u32>) {
        let (s, from, _) = *self.path.last().expect("a ray in flight");
        (s, from)
    }
}

impl Observer for SampleMargin<'_> {
    fn ray(&mut self, ray: &Ray, t_max: f32, hit: Option<&Hit>) {
        if self.weight() < MIN_WEIGHT {
            return;
        }
        let (sens, from) = self.current();
        let m = self.margins.ray_margin(ray, t_max, hit, from, sens, false);
        self.note("hit", m);
    }

    fn surface(&mut self, ray: &Ray, hit: &Hit, it: &Interaction, scatter: &Scatter) {
        let (sens, from) = self.current();
        let mg = self.margins;
        let d = mg.diagonal;
        let len = ray.d.as_dvec3().length();
        let dir = ray.d.as_dvec3() / len;
        let s = f64::from(hit.hit.t) * len;
        // How far the ray and the surface may move apart sideways here: the surface's own move
        // is counted once per shape, so a ray crossing a glass body is not charged for its
        // exit surface moving apart from its entry surface (a shape moves as one).
        let same_shape = from.is_some_and(|p| {
            mg.scene.prim_shape[p as usize] == mg.scene.prim_shape[hit.prim as usize]
        });
        let own_move = if same_shape { 0.0 } else { d };
        let lateral = sens.lateral + sens.angular * s + own_move;
        let (curvature, tilt, shading_tilt) = mg.shape[hit.prim as usize];
        let cos_geo = dir.dot(it.n_geo.as_dvec3()).abs();
        let cos_in = dir.dot(it.n_shading.as_dvec3()).abs();
        // A sideways shift `lateral` moves the hit along the surface by `lateral / cos`,
        // turning the shading normal by the curvature times that; normals (directions) are
        // perturbed by `ρ` themselves, and a flat triangle's face by its corners' moves.
        let footprint = lateral / cos_geo.max(MIN_COS);
        let mut dn_shading = curvature * footprint + shading_tilt;
        let dn_geo = curvature * footprint + tilt;
        // The direction of arrival turns with the ray's angular sensitivity and, seen from the
        // vertex, with its origin's shift.
        let turn = sens.angular + sens.lateral / s.max(f64::MIN_POSITIVE);
        // Which side the ray arrives from (geometric and shading normals).
        self.note("side", cos_geo.min(1.0).asin() / (turn + dn_geo));
        self.note("shading side", cos_in.min(1.0).asin() / (turn + dn_shading));
        let (bsdf, at) = mg.scene.bsdf_at(it);
        // A normal or bump map decides twice more: whether its normal is flipped towards the
        // viewer, and, per lobe, whether the lobe lies on the same side of both normals.
        let mut n_shade = it.n_shading.as_dvec3();
        if let Some(maps) = bsdf.map_normals(-ray.d.normalize(), it.n_shading, at) {
            let dn = turn + dn_shading;
            self.note(
                "map flip",
                dir.dot(maps.unflipped.as_dvec3()).abs().min(1.0).asin() / dn,
            );
            for lobe in scatter.lobes().iter().flatten() {
                let wi = lobe.wi.as_dvec3().normalize();
                let gate = wi
                    .dot(maps.n_map.as_dvec3())
                    .abs()
                    .min(wi.dot(n_shade).abs());
                self.note("map side", gate.min(1.0).asin() / dn);
            }
            n_shade = maps.n_map.as_dvec3();
            // The map bends the normal as a curvature would: its rate of turn along the
            // surface (a difference over a small uv step), times the footprint.
            if let Some(derivs) = at.derivs {
                let step = 1.0 / 1024.0;
                let turn_along = |du: glam::Vec2, dp: Vec3| {
                    let moved = crate::texture::TexPoint {
                        uv: at.uv + du,
                        ..at
                    };
                    let len = f64::from(dp.length()) * f64::from(step);
                    match bsdf.map_normals(-ray.d.normalize(), it.n_shading, moved) {
                        Some(m) if len > 0.0 => m.n_map.as_dvec3().angle_between(n_shade) / len,
                        _ => 0.0,
                    }
                };
                let bend = turn_along(glam::Vec2::new(step, 0.0), derivs.dp_du)
                    .max(turn_along(glam::Vec2::new(0.0, step), derivs.dp_dv));
                if bend.is_finite() {
                    dn_shading += bend * footprint;
                }
            }
        }
        // A texture's jump (a nearest-filtered texel's edge, a checkerboard's): how far the
        // hit must move along the surface to cross it, seen sideways from the ray.
        if bsdf.uses_uv() {
            let mut textures = Vec::new();
            bsdf.textures(&mut textures);
            let gap = textures
                .iter()
                .filter_map(|(t, _)| t.edge_distance(it.uv))
                .fold(f64::INFINITY, f64::min);
            if gap.is_finite() {
                let shape = &mg.scene.shapes[it.shape as usize];
                let [du, dv] = mg.scene.dp_duv(shape, it);
                let per_uv = f64::from(du.length().min(dv.length()));
                self.note("texture edge", gap * per_uv * cos_geo / lateral);
            }
        }
        // Total internal reflection or refraction.
        let mut eta_ti = 1.0;
        if let Some(eta) = bsdf.refraction_eta() {
            let cos_in = dir.dot(n_shade).abs();
            let c = dir.dot(n_shade);
            // Arriving from inside (along the normal), the ray goes from η to 1.
            eta_ti = if c > 0.0 {
                f64::from(eta)
            } else {
                1.0 / f64::from(eta)
            };
            if eta_ti > 1.0 {
                let critical = (1.0 / eta_ti).asin();
                let theta = cos_in.min(1.0).acos();
                self.note(
                    "critical angle",
                    (theta - critical).abs() / (turn + dn_shading),
                );
            }
        }
        // Hard light edges at lit points.
        let lit = matches!(scatter, Scatter::Diffuse { .. } | Scatter::Mixed { .. });
        if lit {
            for light in &mg.scene.lights {
                if let Some((angle, dist)) = light.hard_edge(it.p) {
                    let turn_l = (lateral + d) / dist.max(f64::MIN_POSITIVE);
                    self.note("light edge", angle / turn_l);
                }
            }
        }
        self.vertices.push(VertexState {
            lateral,
            angular: sens.angular,
            cos_in,
            normal: dn_shading,
            eta_ti,
            prim: hit.prim,
            front: dir.dot(it.n_geo.as_dvec3()) < 0.0,
        });
    }

    fn shadow(&mut self, shadow: &Ray, t_max: f32, blocked: bool) {
        if self.weight() < MIN_WEIGHT {
            return;
        }
        let v = *self.vertices.last().expect("a shadow ray leaves a vertex");
        // From the vertex's uncertainty at one end to the light's own `D` at the other.
        let sens = Sensitivity {
            lateral: v.lateral.max(self.margins.diagonal),
            angular: 0.0,
        };
        let m = self
            .margins
            .ray_margin(shadow, t_max, None, Some(v.prim), sens, blocked);
        self.note("shadow", m);
    }

    fn enter(&mut self, it: &Interaction, lobe: &SpecularLobe) {
        let v = *self.vertices.last().expect("a lobe leaves a vertex");
        let wi = lobe.wi.as_dvec3().normalize();
        let cos_out = wi.dot(it.n_shading.as_dvec3()).abs();
        // A lobe leaving on the side the ray arrived from is a reflection.
        let refracted = (wi.dot(it.n_geo.as_dvec3()) > 0.0) != v.front;
        let (lateral, angular) = if refracted {
            // Snell's law to first order: sin θt = η sin θi gives dθt = r·dθi with
            // r = η cos θi / cos θt, and the outgoing direction turns by r·dφin + (1 − r)·dφn;
            // a beam's width changes by cos θt / cos θi.
            let r = v.eta_ti * v.cos_in / cos_out.max(MIN_COS);
            let stretch = cos_out / v.cos_in.max(MIN_COS);
            (
                v.lateral * stretch,
                r * v.angular + (1.0 - r).abs() * v.normal,
            )
        } else {
            // A mirror: the outgoing direction turns by dφin + 2·dφn.
            (v.lateral, v.angular + 2.0 * v.normal)
        };
        let weight = self.weight() * f64::from(lobe.weight.max_element());
        self.path
            .push((Sensitivity { lateral, angular }, Some(v.prim), weight));
    }

    fn leave(&mut self) {
        self.path.pop();
        // The vertex hit by the lobe just finished (if it hit anything) is done too.
        while self.vertices.len() > self.path.len() {
            self.vertices.pop();
        }
    }
}

/// What the margins of a scene are measured with.
pub struct Margins<'a> {
    scene: &'a Scene,
    near: Proximity,
    /// The diagonal `D` of the scene's bounding box.
    diagonal: f64,
    /// The largest absolute world coordinate of the scene's bounding box (the anchor added).
    max_abs_coordinate: f64,
    /// For each primitive, its curvature (0 for flat ones) and how far its geometric and its
    /// shading normal turn per unit `ρ` on their own (a triangle's face with its corners moving
    /// by `D` each: `D` over its smallest height; vertex normals and the analytic shapes'
    /// normals, directions: 1).
    shape: Vec<(f64, f64, f64)>,
    /// For each triangle, its plane `n·x = w` (`n` unit, in f64); `None` for the others.
    planes: Vec<Option<(DVec3, f64)>>,
    /// For each primitive, a sphere around it (centre, radius): a ray passing it farther than
    /// a margin allows is left before its crossing is measured.
    spheres: Vec<(DVec3, f64)>,
    /// For each triangle, across each edge (corner k to k + 1), the triangle of the same shape
    /// that continues it without a seam (the same corners, vertex normals and uvs there, and
    /// with no vertex normals the same plane within [`SEAM_ANGLE`]), or `u32::MAX`. A ray
    /// that crosses such an edge from one to the other changes nothing it sees, so the edge
    /// is no decision — unless the two face the ray from opposite sides (a silhouette).
    neighbours: Vec<[u32; 3]>,
}

/// Faces of a mesh without vertex normals whose planes differ by less than this angle
/// (radians) shade alike across their shared edge.
const SEAM_ANGLE: f64 = 1e-5;

impl std::fmt::Debug for Margins<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Margins")
            .field("diagonal", &self.diagonal)
            .finish_non_exhaustive()
    }
}

impl<'a> Margins<'a> {
    #[must_use]
    pub fn new(scene: &'a Scene) -> Self {
        let bounds: Vec<Aabb> = scene.primitives.iter().map(Primitive::bounds).collect();
        let (mut min, mut max) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for b in &bounds {
            min = min.min(b.min.as_dvec3());
            max = max.max(b.max.as_dvec3());
        }
        let max_abs_coordinate = (min + scene.anchor)
            .abs()
            .max((max + scene.anchor).abs())
            .max_element();
        let max_abs_coordinate = if max_abs_coordinate.is_finite() {
            max_abs_coordinate
        } else {
            0.0
        };
        let diagonal = (max - min).length();
        let diagonal = if diagonal.is_finite() && diagonal > 0.0 {
            diagonal
        } else {
            1.0
        };
        let shape = scene
            .primitives
            .iter()
            .enumerate()
            .map(|(i, p)| primitive_shape(scene, i as u32, p, diagonal))
            .collect();
        let planes: Vec<Option<(DVec3, f64)>> = scene
            .primitives
            .iter()
            .map(|prim| match prim {
                Primitive::Triangle(tri) => {
                    let p = tri.p.map(|q| q.as_dvec3());
                    let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
                    n.is_finite().then(|| (n, n.dot(p[0])))
                }
                Primitive::Sphere(_) | Primitive::Disk(_) | Primitive::Cylinder(_) => None,
            })
            .collect();
        let neighbours = seamless_neighbours(scene, &planes);
        let spheres = bounds
            .iter()
            .map(|b| {
                let (lo, hi) = (b.min.as_dvec3(), b.max.as_dvec3());
                let c = (lo + hi) * 0.5;
                // Rounded up: the sphere must hold the box.
                (
                    c,
                    (hi - lo).length() * 0.5 * (1.0 + 1e-12) + f64::MIN_POSITIVE,
                )
            })
            .collect();
        Self {
            scene,
            near: Proximity::new(&bounds),
            diagonal,
            max_abs_coordinate,
            shape,
            planes,
            spheres,
            neighbours,
        }
    }

    /// The diagonal `D` margins are relative to.
    #[must_use]
    pub fn diagonal(&self) -> f64 {
        self.diagonal
    }

    /// Which edges of primitive `p` a ray along `d` crosses without a seam.
    fn seamless(&self, p: u32, d: DVec3) -> [bool; 3] {
        let Some(nb) = self.neighbours.get(p as usize) else {
            return [false; 3];
        };
        let side = |q: u32| self.planes[q as usize].map_or(0.0, |(n, _)| n.dot(d).signum());
        let own = side(p);
        nb.map(|q| q != u32::MAX && own != 0.0 && side(q) == own)
    }

    /// The margin of one camera sample's path tree, traced by `whitted` (which must trace this
    /// scene) from `ray`: the smallest over its decisions on sub-paths carrying at least
    /// [`MIN_WEIGHT`], at most [`CAP`].
    pub fn sample(&self, whitted: &Whitted<'_, Robust>, ray: &Ray, t_max: f32) -> f64 {
        self.observe(whitted, ray, t_max, false).0
    }

    /// Every decision of one camera sample's path tree, in the order the integrator makes
    /// them, with its margin (for showing why a pixel is flagged).
    pub fn decisions(&self, whitted: &Whitted<'_, Robust>, ray: &Ray, t_max: f32) -> Vec<Decision> {
        self.observe(whitted, ray, t_max, true).1
    }

    fn observe(
        &self,
        whitted: &Whitted<'_, Robust>,
        ray: &Ray,
        t_max: f32,
        log: bool,
    ) -> (f64, Vec<Decision>) {
        let mut obs = SampleMargin {
            margins: self,
            path: vec![(
                Sensitivity {
                    lateral: self.diagonal,
                    angular: 0.0,
                },
                None,
                1.0,
            )],
            vertices: Vec::new(),
            min: CAP,
            log: log.then(Vec::new),
        };
        let mut counts = RayCounts::default();
        let _ = whitted.camera_radiance_observed(ray, t_max, &mut counts, &mut obs);
        (obs.min.clamp(0.0, CAP), obs.log.unwrap_or_default())
    }

    /// The margin of a ray's decision: its nearest hit `hit` (closest-hit rays) or `blocked`
    /// (shadow rays, `hit` = `None`), `from` the primitive it leaves.
    fn ray_margin(
        &self,
        ray: &Ray,
        t_max: f32,
        hit: Option<&Hit>,
        from: Option<u32>,
        sens: Sensitivity,
        blocked: bool,
    ) -> f64 {
        let Some(line) = Line::new(ray) else {
            return CAP;
        };
        let d = self.diagonal;
        let t_hit = hit.map(|h| f64::from(h.hit.t));
        // The segment the decision covers: to the hit, the light, or out of the scene.
        let t_end = t_hit.unwrap_or_else(|| {
            if t_max.is_finite() {
                f64::from(t_max)
            } else {
                (line.o.length() + 2.0 * d) / line.len + 2.0 * d / line.len
            }
        });
        let gain = |t: f64| sens.lateral + sens.angular * t.max(0.0) * line.len + d;
        let reach = (CAP * gain(t_end)).min(0.05 * d + CAP * d);
        let mut min = f64::INFINITY;
        // Shadow rays: blocked until every blocker is missed (the largest of their margins),
        // free until any near primitive is hit (the smallest).
        let mut blockers = 0.0f64;
        self.near.near(line.o, line.d, t_end, reach, |p| {
            let prim = &self.scene.primitives[p as usize];
            let is_hit = hit.is_some_and(|h| h.prim == p);
            // A plane crossed outside the segment matters only by its distance from the ends
            // (and not at all for a blocked shadow ray): most of the primitives near a ray
            // are left here, before their boundary is measured.
            if !is_hit && !blocked {
                // Farther from the line than any margin still to find: no decision here. (A
                // blocker of a blocked shadow ray lies on the line: not farther.)
                let (c, r) = self.spheres[p as usize];
                let apart = (c - line.o).cross(line.dir).length() - r;
                if apart > 0.0 && apart / gain(t_end) >= min.min(CAP) {
                    return;
                }
            }
            if let (Some((n, w)), false) = (self.planes[p as usize], is_hit) {
                let denom = n.dot(line.d);
                if denom != 0.0 {
                    let t = (w - n.dot(line.o)) / denom;
                    if !(t > 0.0 && t < t_end) {
                        if blocked {
                            return;
                        }
                        let gap = if t >= t_end { t - t_end } else { -t };
                        let depth = gap * denom.abs();
                        if depth / gain(t.clamp(0.0, t_end)) >= min.min(CAP) {
                            return;
                        }
                    }
                }
            }
            let Some(c) = crossing(&line, prim, self.seamless(p, line.d)) else {
                return;
            };
            let is_from = from == Some(p);
            // The crossings to judge: the first, and for a primitive met twice the second.
            // Of a primitive hit, the crossing nearest the hit is the hit; any other is judged
            // as another primitive's would be.
            let hit_root = match (is_hit, c.second, t_hit) {
                (true, Some((t2, _)), Some(th)) if (t2 - th).abs() < (c.t - th).abs() => 1,
                _ => 0,
            };
            let mut judge = |root: usize, t: f64, cos: f64, inside: bool| {
                let is_hit = is_hit && root == hit_root;
                let length = if is_hit {
                    // The primitive hit: its own boundary, and its distance from the origin.
                    let depth = if is_from {
                        f64::INFINITY
                    } else {
                        t.abs() * line.len * cos
                    };
                    c.lateral.min(depth)
                } else if is_from && (t * line.len).abs() <= reach + d * 1e-9 {
                    // The surface the ray leaves, at the origin: its offset decides that.
                    return;
                } else if hit.is_none() && blocked && inside && t > 0.0 && t < t_end {
                    // A blocker: missed only across its boundary or past an end.
                    let ends = t.min(t_end - t) * line.len * cos;
                    blockers = blockers.max(c.lateral.min(ends) / gain(t));
                    return;
                } else if inside && t > 0.0 && t < t_end {
                    // Exactly in front of the decided hit, or blocking a free shadow ray:
                    // the exact line and the decision disagree.
                    0.0
                } else if inside {
                    // Behind the end or the origin: how far its surface is from them.
                    let gap = if t >= t_end { t - t_end } else { -t };
                    gap * line.len * cos
                } else if t > 0.0 && t < t_end {
                    // A near miss in front of the end.
                    c.lateral
                } else {
                    return;
                };
                let m = length / gain(t.clamp(0.0, t_end));
                if m < min {
                    min = m;
                }
            };
            judge(0, c.t, c.cos, c.inside);
            if let Some((t2, cos2)) = c.second {
                judge(1, t2, cos2, true);
            }
        });
        if blocked {
            return blockers.min(CAP);
        }
        min.min(reach / gain(t_end)).min(CAP)
    }
}

/// The seamless neighbour of every triangle edge ([`Margins::neighbours`]).
fn seamless_neighbours(scene: &Scene, planes: &[Option<(DVec3, f64)>]) -> Vec<[u32; 3]> {
    use std::collections::HashMap;
    let mut out = vec![[u32::MAX; 3]; scene.primitives.len()];
    let key = |a: Vec3, b: Vec3| {
        let (a, b) = (
            a.to_array().map(f32::to_bits),
            b.to_array().map(f32::to_bits),
        );
        if a <= b { (a, b) } else { (b, a) }
    };
    for (index, shape) in scene.shapes.iter().enumerate() {
        let first = shape.first_prim as usize;
        let count = scene.prim_shape[first.min(scene.prim_shape.len())..]
            .iter()
            .take_while(|&&s| s as usize == index)
            .count();
        let mut edges: HashMap<_, (u32, usize)> = HashMap::new();
        for id in first..first + count {
            let Primitive::Triangle(tri) = &scene.primitives[id] else {
                continue;
            };
            for k in 0..3 {
                let (a, b) = (tri.p[k], tri.p[(k + 1) % 3]);
                match edges.remove(&key(a, b)) {
                    None => {
                        edges.insert(key(a, b), (id as u32, k));
                    }
                    Some((other, j)) => {
                        if continues(scene, shape, planes, (id, k), (other as usize, j)) {
                            out[id][k] = other;
                            out[other as usize][j] = id as u32;
                        }
                    }
                }
            }
        }
    }
    out
}

/// Whether triangles `a` and `b` (edge `a.1` of one, `b.1` of the other, the same corners)
/// shade alike across it.
fn continues(
    scene: &Scene,
    shape: &crate::scene::Shape,
    planes: &[Option<(DVec3, f64)>],
    a: (usize, usize),
    b: (usize, usize),
) -> bool {
    let local = |id: usize| id - shape.first_prim as usize;
    let (Primitive::Triangle(ta), Primitive::Triangle(tb)) =
        (&scene.primitives[a.0], &scene.primitives[b.0])
    else {
        return false;
    };
    // The corners of `b` at edge `a`'s two ends.
    let at = |t: &crate::shape::Triangle, p: Vec3| t.p.iter().position(|&q| q == p);
    let ends = [ta.p[a.1], ta.p[(a.1 + 1) % 3]];
    let (Some(i0), Some(i1)) = (at(tb, ends[0]), at(tb, ends[1])) else {
        return false;
    };
    let ja = [a.1, (a.1 + 1) % 3];
    let jb = [i0, i1];
    if let Some(normals) = &shape.vertex_normals {
        let (na, nb) = (&normals[local(a.0)], &normals[local(b.0)]);
        if ja.iter().zip(&jb).any(|(&x, &y)| na[x] != nb[y]) {
            return false;
        }
    } else {
        match (planes[a.0], planes[b.0]) {
            (Some((na, _)), Some((nb, _))) if na.angle_between(nb) < SEAM_ANGLE => {}
            _ => return false,
        }
    }
    if let crate::scene::SurfaceUv::PerVertex(uvs) = &shape.uv {
        let (ua, ub) = (&uvs[local(a.0)], &uvs[local(b.0)]);
        if ja.iter().zip(&jb).any(|(&x, &y)| ua[x] != ub[y]) {
            return false;
        }
    }
    true
}

/// A primitive's curvature and how far its geometric and its shading normal turn per unit `ρ`
/// of their own (`margins::Margins::shape`).
fn primitive_shape(scene: &Scene, id: u32, prim: &Primitive, diagonal: f64) -> (f64, f64, f64) {
    match prim {
        Primitive::Sphere(s) => {
            let r = f64::from(s.radius).max(f64::MIN_POSITIVE);
            (1.0 / r, 1.0, 1.0)
        }
        Primitive::Triangle(tri) => {
            let p = tri.p.map(|q| q.as_dvec3());
            let e = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
            let area2 = e[0].cross(e[2]).length();
            let longest = e.iter().map(|e| e.length()).fold(0.0, f64::max);
            let height = if longest > 0.0 { area2 / longest } else { 0.0 };
            let height = height.max(diagonal * 1e-12);
            let shape = &scene.shapes[scene.prim_shape[id as usize] as usize];
            let curvature = shape.vertex_normals.as_ref().map_or(0.0, |normals| {
                let n = normals[(id - shape.first_prim) as usize].map(|n| n.as_dvec3());
                let spread = n[0]
                    .angle_between(n[1])
                    .max(n[1].angle_between(n[2]))
                    .max(n[2].angle_between(n[0]));
                let mean_edge = e.iter().map(|e| e.length()).sum::<f64>() / 3.0;
                if spread.is_finite() && mean_edge > 0.0 {
                    spread / mean_edge
                } else {
                    0.0
                }
            });
            // A flat face's normal is its corners' (each moved by `D`); vertex normals are
            // directions of their own.
            let tilt = diagonal / height;
            let shading = if shape.vertex_normals.is_some() {
                1.0
            } else {
                tilt
            };
            (curvature, tilt, shading)
        }
        Primitive::Disk(disk) => {
            let _ = disk;
            (0.0, 1.0, 1.0)
        }
        Primitive::Cylinder(cyl) => {
            let m = cyl.frame.world_from_object().matrix3;
            let r = m
                .x_axis
                .length()
                .min(m.y_axis.length())
                .max(f64::MIN_POSITIVE);
            (1.0 / r, 1.0, 1.0)
        }
    }
}

/// The map of a rendered window: per pixel, the smallest margin over the samples with weight
/// in it, and the share of its filter weight (`|w|`) from samples with margins below the
/// threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct MarginMap {
    pub width: u32,
    pub height: u32,
    pub threshold: f64,
    /// The scene's bounding-box diagonal `D` (the unit's length) and its largest absolute
    /// world coordinate.
    pub diagonal: f64,
    pub max_abs_coordinate: f64,
    pub min: Vec<f32>,
    pub low_weight: Vec<f32>,
}

impl MarginMap {
    /// Pixels whose smallest margin lies below the threshold.
    #[must_use]
    pub fn flagged(&self) -> usize {
        self.min
            .iter()
            .filter(|&&m| f64::from(m) < self.threshold)
            .count()
    }
}

/// Pixel rows whose samples [`margin_map`] holds at once (with those within the filter's
/// reach).
const BAND: u32 = 16;

/// The margin map of `window` with `n`×`n` samples per pixel, the samples weighed by the
/// scene's filter as the render weighs them, on the render's threads (`pool`), with a progress
/// bar on the terminal if `progress`. The map is the same for every thread count.
#[must_use]
pub fn margin_map(
    whitted: &Whitted<'_, Robust>,
    window: Window,
    n: u32,
    threshold: f64,
    pool: &rayon::ThreadPool,
    progress: bool,
) -> MarginMap {
    use rayon::prelude::*;
    let scene = whitted.scene;
    let margins = Margins::new(scene);
    let cam = &scene.camera;
    let filter = scene.filter;
    let reach = i64::from(filter.reach());
    let border = i64::from(scene.sample_border);
    let n64 = i64::from(n);
    let (sx0, sx1) = (
        (i64::from(window.x) - reach).max(-border),
        (i64::from(window.x + window.width) + reach).min(i64::from(cam.width) + border),
    );
    let (sy0, sy1) = (
        (i64::from(window.y) - reach).max(-border),
        (i64::from(window.y + window.height) + reach).min(i64::from(cam.height) + border),
    );
    let cols = ((sx1 - sx0) * n64) as usize;
    let weight = |p: u32, q0: i64, k: usize| {
        let k = k as i64;
        let (s, _) = cell_centre_at(q0 + k / n64, 0, (k % n64) as u32, 0, n);
        filter.weight(p, s)
    };
    let mut min = Vec::with_capacity((window.width * window.height) as usize);
    let mut low_weight = Vec::with_capacity(min.capacity());
    let bands = window.height.div_ceil(BAND);
    let bar = if progress {
        let pb = indicatif::ProgressBar::new(u64::from(bands));
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "margins {spinner} [{elapsed_precise}] {wide_bar} {percent:>3}% eta {eta}",
            )
            .expect("static template"),
        );
        pb
    } else {
        indicatif::ProgressBar::hidden()
    };
    // A band of pixel rows at a time, with the sample rows within the filter's reach of it:
    // memory for a band's samples, whatever the image's size.
    for band in 0..bands {
        let by0 = window.y + band * BAND;
        let by1 = (by0 + BAND).min(window.y + window.height);
        let qy0 = (i64::from(by0) - reach).max(sy0);
        let qy1 = (i64::from(by1) + reach).min(sy1);
        let rows = ((qy1 - qy0) * n64) as usize;
        // Each sample's margin, row by row of the band's sample grid.
        let samples: Vec<f32> = pool.install(|| {
            (0..rows)
                .into_par_iter()
                .flat_map_iter(|r| {
                    let r = r as i64;
                    let margins = &margins;
                    (0..cols as i64).map(move |c| {
                        let (sx, sy) = cell_centre_at(
                            sx0 + c / n64,
                            qy0 + r / n64,
                            (c % n64) as u32,
                            (r % n64) as u32,
                            n,
                        );
                        let (ray, t_max) = cam.generate_ray(sx, sy);
                        margins.sample(whitted, &ray, t_max) as f32
                    })
                })
                .collect()
        });
        for y in by0..by1 {
            let rlo = ((i64::from(y) - reach).max(qy0) - qy0) * n64;
            let rhi = ((i64::from(y) + reach + 1).min(qy1) - qy0) * n64;
            for x in window.x..window.x + window.width {
                let clo = ((i64::from(x) - reach).max(sx0) - sx0) * n64;
                let chi = ((i64::from(x) + reach + 1).min(sx1) - sx0) * n64;
                let (mut m, mut low, mut total) = (CAP as f32, 0.0f64, 0.0f64);
                for r in rlo as usize..rhi as usize {
                    let wy = weight(y, qy0, r);
                    if wy == 0.0 {
                        continue;
                    }
                    for c in clo as usize..chi as usize {
                        let wx = weight(x, sx0, c);
                        if wx == 0.0 {
                            continue;
                        }
                        let w = (f64::from(wx) * f64::from(wy)).abs();
                        let s = samples[r * cols + c];
                        m = m.min(s);
                        total += w;
                        if f64::from(s) < threshold {
                            low += w;
                        }
                    }
                }
                min.push(m);
                low_weight.push(if total > 0.0 {
                    (low / total) as f32
                } else {
                    0.0
                });
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    MarginMap {
        width: window.width,
        height: window.height,
        threshold,
        diagonal: margins.diagonal,
        max_abs_coordinate: margins.max_abs_coordinate,
        min,
        low_weight,
    }
}
