//! Where a ray gets its colour: Whitted-style radiance (`docs/design.md` §1), identical in meaning to the
//! `whitted` integrator the validation suite registers in Mitsuba 3.
//!
//! * A ray that escapes sees the background (`constant` or `envmap`, or black).
//! * At a diffuse surface, the radiance is the sum over the delta lights of
//!   `ρ/π · cos θi · E` for each unoccluded light on the side the surface is seen from, `E` the irradiance normal to the direction
//!   towards it ([`crate::light::Light::incident`]: `I / d²` for point and spot lights), and the
//!   path ends there.
//! * At a conductor or dielectric, every non-zero specular lobe is traced (both reflection and
//!   refraction at a dielectric: deterministic splitting, no Russian roulette, no clamping).
//! * A BSDF with both (plastic, blendbsdf) does both: its diffuse parts are lit by the point
//!   lights, and its specular lobes are traced while bounces are left.
//! * `max_depth` bounds the number of specular bounces: a path that would need one more
//!   contributes 0.
//!
//! A render traces camera samples together ([`Whitted::camera_radiance_many`]): their path
//! trees bounce by bounce, each bounce's rays and shadow rays in packets, summed bottom up with
//! the operations of one ray at a time, so the values are [`Whitted::camera_radiance`]'s bit
//! for bit. Under the [`Robust`] policy, the point lights' terms at a wave's diffuse hits and
//! the lobes of its dielectric hits are made 16 hits at a time, in vectorised loops with the
//! scalar operations (`lanes`).
//!
//! What a path tree decided can be watched without a second copy of it: an [`Observer`] passed
//! to [`Whitted::camera_radiance_observed`] is told of every ray's hit, surface, shadow ray and
//! lobe as the one-ray-at-a-time recursion makes them (`crate::margins` measures their
//! margins so); the render's [`Unobserved`] compiles to nothing.
//!
//! Secondary rays start where the [`Policy`] says — for refray's own, [`Robust`], at
//! [`offset_ray_origin`], on the side of the geometric normal they leave through; shadow rays end
//! exactly at the light (`t_max = 1` on the unnormalized direction), or, for a directional light,
//! never (`t_max = ∞`).

use glam::Vec3;

use crate::accel::{Hit, HitLanes, Intersector};
use crate::bsdf::{
    Bsdf, MAX_LOBES, Scatter, SpecularLobe, diffuse_eval, diffuse_parts_eval, sees_front,
};
use crate::fresnel::{Exact, FresnelModel};
use crate::light::{Arriving, Light, LightModel, ShadowEnd, intensity_term};
use crate::ray::{Ray, RayLanes, RaySlice, offset_ray_origin};
use crate::scene::{Interaction, Scene, surface_normals};
use crate::shape::{Primitive, SurfacePoint};
use crate::texture::TexPoint;
use lanes::{DielectricHits, DiffuseHits, GlassLobes, MIN_RUN, SphereHits};
use route::{HitRoute, LightRoute, Routes, ShapeRoute};

mod lanes;
pub mod route;

/// Counts of rays cast, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RayCounts {
    pub camera: u64,
    /// Reflected and refracted rays.
    pub specular: u64,
    pub shadow: u64,
}

impl RayCounts {
    #[must_use]
    pub fn total(&self) -> u64 {
        self.camera + self.specular + self.shadow
    }

    pub fn add(&mut self, o: &RayCounts) {
        self.camera += o.camera;
        self.specular += o.specular;
        self.shadow += o.shadow;
    }
}

/// What watches a path tree being traced ([`Whitted::camera_radiance_observed`]): told of
/// each decision as one ray at a time makes it, it changes none of them. [`Unobserved`] is
/// the render's (every call inlines to nothing); `crate::margins` measures how close each
/// decision came to going the other way.
pub trait Observer {
    /// `ray` was traced with `t` in `(0, t_max)`, and `hit` is its nearest hit.
    fn ray(&mut self, ray: &Ray, t_max: f32, hit: Option<&Hit>);
    /// `hit` (on `ray`) is the surface `it`, whose BSDF does `scatter` towards the ray's origin.
    fn surface(&mut self, ray: &Ray, hit: &Hit, it: &Interaction, scatter: &Scatter);
    /// A shadow ray with `t` in `(0, t_max)` was found `blocked` or not.
    fn shadow(&mut self, shadow: &Ray, t_max: f32, blocked: bool);
    /// The path goes on from `it` along `lobe` (its ray is the next [`Observer::ray`]).
    fn enter(&mut self, it: &Interaction, lobe: &SpecularLobe);
    /// The lobe last entered is finished.
    fn leave(&mut self);
}

/// The render's observer: nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Unobserved;

impl Observer for Unobserved {
    #[inline(always)]
    fn ray(&mut self, _: &Ray, _: f32, _: Option<&Hit>) {}
    #[inline(always)]
    fn surface(&mut self, _: &Ray, _: &Hit, _: &Interaction, _: &Scatter) {}
    #[inline(always)]
    fn shadow(&mut self, _: &Ray, _: f32, _: bool) {}
    #[inline(always)]
    fn enter(&mut self, _: &Interaction, _: &SpecularLobe) {}
    #[inline(always)]
    fn leave(&mut self) {}
}

/// The method choices the integrator leaves open: where a spawned ray starts, which Fresnel
/// reflectance BSDFs use, how a point light falls off with distance (and a spot light with
/// angle, and where a spot's texture and a projector's image are read: the supertrait
/// [`LightModel`]). [`Robust`] is refray's
/// own; [`crate::methods::Variants`] picks the classic alternatives at run time for the atlas.
/// The integrator is generic over its policy, so a default render is compiled with the robust
/// methods inlined and no branch on the variants.
pub trait Policy: Sync + LightModel + 'static {
    type Fresnel: FresnelModel;

    /// The Fresnel model BSDFs evaluate.
    fn fresnel(&self) -> &Self::Fresnel;

    /// The origin of a ray leaving the surface at `it` in direction `w`.
    fn spawn_origin(&self, it: &Interaction, w: Vec3) -> Vec3;

    /// [`Policy::spawn_origin`] for several rays leaving the same `it`, with `cache` (empty at
    /// first, then kept for `it`) to reuse what they share. The same origin as `spawn_origin`.
    #[inline(always)]
    fn spawn_origin_cached(&self, it: &Interaction, w: Vec3, cache: &mut SpawnCache) -> Vec3 {
        let _ = cache;
        self.spawn_origin(it, w)
    }

    /// The divisor of a point light's intensity at squared distance `dist2`.
    #[inline(always)]
    fn falloff(&self, dist2: f32) -> f32 {
        dist2
    }

    /// What `bsdf` does towards `wo` about the shading normal `n`, its textures evaluated at
    /// `at`, into `out`.
    #[inline(always)]
    fn scatter(&self, out: &mut Scatter, bsdf: &Bsdf, wo: Vec3, n: Vec3, at: TexPoint<'_>) {
        bsdf.scatter_into(out, wo, n, at, self.fresnel());
    }
}

/// Origins already computed for rays leaving one interaction, by side of its geometric normal
/// (front, back); see [`Policy::spawn_origin_cached`].
#[derive(Clone, Copy, Debug, Default)]
pub struct SpawnCache([Option<Vec3>; 2]);

/// refray's transport policy: rays spawned past the hit point's rounding-error bound
/// ([`offset_ray_origin`]), exact Fresnel, inverse-square falloff.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Robust;

impl LightModel for Robust {}

impl Policy for Robust {
    type Fresnel = Exact;

    #[inline(always)]
    fn fresnel(&self) -> &Exact {
        &Exact
    }

    #[inline(always)]
    fn spawn_origin(&self, it: &Interaction, w: Vec3) -> Vec3 {
        offset_ray_origin(it.p, it.p_error, it.n_geo, w)
    }

    /// [`offset_ray_origin`] depends on `w` only through the side `w.dot(n_geo) < 0`, so rays
    /// to several lights from one hit share one of two origins.
    #[inline(always)]
    fn spawn_origin_cached(&self, it: &Interaction, w: Vec3, cache: &mut SpawnCache) -> Vec3 {
        let side = usize::from(w.dot(it.n_geo) < 0.0);
        // A match, not `get_or_insert_with`: its closure would not be inlined.
        match cache.0[side] {
            Some(o) => o,
            None => {
                let o = offset_ray_origin(it.p, it.p_error, it.n_geo, w);
                cache.0[side] = Some(o);
                o
            }
        }
    }
}

/// Whitted radiance over one scene and one intersector, with the methods of policy `P`.
#[derive(Clone)]
pub struct Whitted<'a, P: Policy = Robust> {
    pub scene: &'a Scene,
    pub accel: &'a dyn Intersector,
    policy: P,
    /// No specular ray is cast once the `counts` passed in reach this many rays in total, so a
    /// path tree that splits at every dielectric stays bounded; the caller sees the count reach
    /// the cap and refuses the result ([`crate::budget`]).
    ray_cap: u64,
    /// The scene's `max_depth`, or a smaller one while the work is estimated.
    max_depth: u32,
    /// The most rays of one bounce [`Whitted::camera_radiance_many`] traces together.
    max_wave: usize,
    /// Which code shades each hit ([`route`]).
    routes: Routes,
}

impl<P: Policy> std::fmt::Debug for Whitted<'_, P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Whitted")
            .field("max_depth", &self.max_depth)
            .finish_non_exhaustive()
    }
}

impl<'a, P: Policy> Whitted<'a, P> {
    #[must_use]
    pub fn new(scene: &'a Scene, accel: &'a dyn Intersector, policy: P) -> Self {
        Self {
            scene,
            accel,
            policy,
            ray_cap: u64::MAX,
            max_depth: scene.max_depth,
            max_wave: MAX_WAVE,
            routes: Routes::new::<P>(scene),
        }
    }

    /// The same integrator, tracing at most `max_depth` specular bounces instead of the scene's.
    #[must_use]
    pub fn with_max_depth(self, max_depth: u32) -> Self {
        Self { max_depth, ..self }
    }

    /// The same integrator, casting no specular ray once its counts reach `ray_cap` rays.
    #[must_use]
    pub fn with_ray_cap(self, ray_cap: u64) -> Self {
        Self { ray_cap, ..self }
    }

    /// The same integrator, tracing at most `max_wave` rays of a bounce together (the rest one
    /// path at a time, with the same values; 4096 by default, smaller to test that).
    #[must_use]
    pub fn with_max_wave(self, max_wave: usize) -> Self {
        Self { max_wave, ..self }
    }

    /// Radiance along a camera ray with `t` in `(0, t_max)`.
    #[must_use]
    pub fn camera_radiance(&self, ray: &Ray, t_max: f32, counts: &mut RayCounts) -> Vec3 {
        self.camera_radiance_observed(ray, t_max, counts, &mut Unobserved)
    }

    /// [`Whitted::camera_radiance`], telling `observer` of every decision its path tree makes
    /// (each ray's hit, each surface, each shadow ray, each lobe entered and left), in the
    /// order one ray at a time makes them. The same value: an observer only watches.
    pub fn camera_radiance_observed<O: Observer>(
        &self,
        ray: &Ray,
        t_max: f32,
        counts: &mut RayCounts,
        observer: &mut O,
    ) -> Vec3 {
        counts.camera += 1;
        self.radiance(ray, t_max, 0, counts, observer)
    }

    /// [`Whitted::camera_radiance`] of each of `rays` (with `t_max[i]`) into `out[i]`, the same
    /// values bit for bit, with the rays of each bounce traced together.
    ///
    /// The camera rays are taken 64 (`BATCH`) at a time, and their path trees breadth first: all
    /// rays of one bounce are traced together ([`Intersector::intersect_many`]), then the
    /// shadow rays from all their hits, one light's side by side
    /// ([`Intersector::occluded_many`]), then the next bounce's rays. Each vertex's radiance
    /// is then assembled bottom up from the same terms, in the same order (lights in order,
    /// then lobes in order), as one ray at a time sums them. A bounce with more than
    /// 4096 (`MAX_WAVE`) rays has the rest traced one path at a time, so the memory stays bounded
    /// however the paths split.
    ///
    /// `tree` holds the buffers, kept by the caller from call to call so that they are
    /// allocated once. The ray cap is checked as each wave's vertices are shaded, before that
    /// wave's shadow rays are counted, so a render that reaches it may cast a few more rays than
    /// one ray at a time would before stopping; it is refused either way.
    pub fn camera_radiance_many(
        &self,
        rays: RaySlice<'_>,
        t_max: &[f32],
        counts: &mut RayCounts,
        out: &mut [Vec3],
        tree: &mut PathTrees,
    ) {
        for ((rays, t_max), out) in rays
            .chunks(BATCH)
            .zip(t_max.chunks(BATCH))
            .zip(out.chunks_mut(BATCH))
        {
            counts.camera += rays.len() as u64;
            tree.start(rays, t_max);
            self.trace_tree(tree, counts);
            for (o, v) in out.iter_mut().zip(&tree.vertices) {
                *o = v.value;
            }
        }
    }

    /// Traces `tree` from its first wave to its last, then sums its vertices bottom up.
    fn trace_tree(&self, tree: &mut PathTrees, counts: &mut RayCounts) {
        let mut wave = 0..tree.vertices.len();
        let mut depth = 0;
        while !wave.is_empty() {
            self.trace_wave(tree, wave.clone(), depth, counts);
            let next = wave.end..tree.vertices.len();
            wave = next;
            depth += 1;
        }
        // Bottom up: every child lies after its parent. A vertex's value is its direct light
        // (zero unless diffuse or mixed, as one ray at a time starts a specular sum), plus each
        // child's weight times its value, in lobe order.
        for i in (0..tree.vertices.len()).rev() {
            let v = tree.vertices[i];
            if v.children > 0 {
                let mut l = v.value;
                for child in &tree.vertices[v.first as usize..][..usize::from(v.children)] {
                    l += child.weight * child.value;
                }
                tree.vertices[i].value = l;
            }
        }
    }

    /// One bounce: the vertices `wave` of `tree` (rays after `depth` bounces) get their hits,
    /// their direct light, and their children in the next wave.
    fn trace_wave(
        &self,
        tree: &mut PathTrees,
        wave: std::ops::Range<usize>,
        depth: u32,
        counts: &mut RayCounts,
    ) {
        if depth > 0 {
            // Reflected and refracted rays alternate in a wave; grouped by the octant of their
            // direction, each packet's rays go much the same way. What a ray is traced with
            // changes no ray's hit, and each vertex is summed from its own terms.
            sort_by_octant(&tree.vertices, wave.clone(), &mut tree.index);
            let n = tree.index.len();
            tree.rays.resize(n);
            tree.t_max.clear();
            tree.t_max.resize(n, f32::INFINITY);
            let [ox, oy, oz] = &mut tree.rays.o;
            let [dx, dy, dz] = &mut tree.rays.d;
            for (k, &i) in tree.index.iter().enumerate() {
                let r = tree.vertices[i].ray;
                (ox[k], oy[k], oz[k]) = (r.o.x, r.o.y, r.o.z);
                (dx[k], dy[k], dz[k]) = (r.d.x, r.d.y, r.d.z);
            }
        }
        self.accel
            .intersect_lanes(tree.rays.slice(), &tree.t_max, &mut tree.hits);
        tree.lights.clear(self.scene.lights.len());
        tree.diffuse.clear();
        tree.glass.clear();
        // Dielectric hits' lobes are made together after the loop, when that cannot change
        // which vertex the ray cap stops or which child overflows the next wave: when every
        // vertex of this wave passes the cap check even after all their children, and the
        // children all fit.
        let most_children = (tree.index.len() * MAX_CHILDREN) as u64;
        let defer_glass = self.routes.lanes
            && depth < self.max_depth
            && most_children <= self.max_wave as u64
            && counts.total() + most_children < self.ray_cap;
        // The hits on plain diffuse triangle meshes go into the diffuse blocks first, in a
        // loop of their own, which also collects the sphere hits (their surface points are
        // made together before the loop below, which takes them in order); the loop below
        // shades the others (and the misses), in order.
        tree.rest.clear();
        tree.spheres.clear();
        self.flat_diffuse_hits(
            tree.rays.slice(),
            &tree.index,
            &tree.hits,
            &mut tree.diffuse,
            &mut tree.spheres,
            &mut tree.rest,
        );
        tree.spheres.finish();
        let mut next_sphere = 0;
        let mut scatter = Scatter::Black;
        for &slot in &tree.rest {
            let (slot, i) = (slot as usize, tree.index[slot as usize]);
            let ray = if depth == 0 {
                tree.rays.get(slot)
            } else {
                tree.vertices[i].ray
            };
            let Some(hit) = &tree.hits.get(slot) else {
                tree.vertices[i].value = self.scene.background.radiance(ray.d);
                continue;
            };
            // `shade`, with a dielectric hit's scattering left for later when it can be.
            let prim = &self.scene.primitives[hit.prim as usize];
            let sphere_point = if let Primitive::Sphere(_) = prim {
                next_sphere += 1;
                Some(tree.spheres.point(next_sphere - 1))
            } else {
                None
            };
            let shape_id = self.scene.prim_shape[hit.prim as usize] as usize;
            let route = self.routes.shape[shape_id];
            if defer_glass
                && let ShapeRoute::PlainGlass {
                    eta,
                    reflectance: r,
                    transmittance: t,
                } = route
            {
                // What the interaction and the BSDF would give, without them: the surface
                // point, the interaction's normals, the constant textures.
                let sp = match (sphere_point, prim) {
                    (Some(sp), _) => Some(sp),
                    (None, Primitive::Triangle(tri)) => {
                        let (p, p_error) = tri.point(hit.hit.b1, hit.hit.b2);
                        let n = self.scene.face_normal(hit.prim, tri);
                        Some(SurfacePoint { p, p_error, n })
                    }
                    _ => None,
                };
                if let Some(sp) = sp {
                    let shape = &self.scene.shapes[shape_id];
                    let (n_geo, n) = surface_normals(shape, hit, sp.n);
                    let surface = [sp.p, sp.p_error, n_geo];
                    tree.glass
                        .push_parts(i as u32, surface, n, -ray.d, eta, r, t);
                    continue;
                }
            }
            let it = match sphere_point {
                Some(sp) => self.scene.interaction_at(hit, sp),
                None => self.scene.interaction(&ray, hit),
            };
            let (bsdf, at) = self.scene.bsdf_at(&it);
            if defer_glass
                && matches!(route, ShapeRoute::PlainGlass { .. } | ShapeRoute::Glass)
                && let Bsdf::Dielectric {
                    eta,
                    specular_reflectance: r,
                    specular_transmittance: t,
                } = bsdf
            {
                let (r, t) = (r.eval(at), t.eval(at));
                tree.glass.push(i as u32, &it, -ray.d, *eta, r, t);
                continue;
            }
            self.policy
                .scatter(&mut scatter, bsdf, -ray.d, it.n_shading, at);
            if self.routes.lanes
                && let Scatter::Diffuse { reflectance, n } = scatter
            {
                // Its terms are made with the wave's other diffuse hits, below; its path ends.
                tree.diffuse.push(i as u32, &it, reflectance, n);
                continue;
            }
            // As `radiance`, with the shadow rays and the lobes' radiance left to be traced with
            // the rest of the wave and the next.
            let batch = &mut tree.lights;
            self.bsdf_terms(&it, &scatter, |k, t| batch.push(k, i, t));
            let lobes = self.lobes_to_trace(&scatter, depth, counts);
            let Some(lobes) = lobes else {
                continue;
            };
            let children = lobes.iter().flatten().filter(|l| l.weight != Vec3::ZERO);
            let children = children.map(|l| {
                (
                    Ray::new(self.policy.spawn_origin(&it, l.wi), l.wi),
                    l.weight,
                )
            });
            self.add_children(&mut tree.vertices, i, children, wave.end, depth, counts);
        }
        if !tree.glass.is_empty() {
            tree.glass_lobes.clear();
            lanes::dielectric_lobes(&tree.glass, &mut tree.glass_lobes);
            for g in &tree.glass_lobes {
                let children = (0..2)
                    .filter(|&k| g.valid[k])
                    .map(|k| (g.rays[k], g.weights[k]));
                let vertex = g.vertex as usize;
                self.add_children(
                    &mut tree.vertices,
                    vertex,
                    children,
                    wave.end,
                    depth,
                    counts,
                );
            }
        }
        // A vertex has at most one term per light, so which vertex's term comes first in a
        // light's list changes no sum.
        tree.diffuse.finish_points();
        self.deferred_terms(&tree.diffuse, &mut tree.lights);
        // One light's shadow rays side by side, lights in order: each vertex's terms are then
        // summed in light order, as one ray at a time sums them (from zero: a vertex's value
        // is still zero here unless its ray escaped).
        for light in &mut tree.lights.by_light {
            counts.shadow += light.rays.len() as u64;
            light.blocked.resize(light.rays.len(), false);
            self.accel
                .occluded_many(light.rays.slice(), &light.t_max, &mut light.blocked);
            let [lx, ly, lz] = &light.l;
            let terms = light.vertex.iter().zip(lx).zip(ly).zip(lz);
            for ((((&i, &x), &y), &z), &blocked) in terms.zip(&light.blocked) {
                if !blocked {
                    tree.vertices[i as usize].value += Vec3::new(x, y, z);
                }
            }
        }
    }

    /// `shade` and the diffuse scattering of the robust policy for the wave's hits on plain
    /// diffuse triangle meshes ([`HitRoute::FlatDiffuse`]), with only what their light terms need: the
    /// point and its error bound (`Triangle::point`, made in lanes later), the face normal as
    /// both normals (negated for flipped normals), and the reflectance, into `diffuse`. A hit
    /// seen from behind the normal scatters nothing, as `Bsdf::scatter` says. The slots of the
    /// other hits and of the misses go into `rest`, in order, and the sphere hits among them
    /// into `spheres`.
    ///
    /// Neighbouring rays mostly hit the same triangle (a wall seen through a pixel): a run of
    /// [`MIN_RUN`] hits or more on one triangle is added with its triangle's values written once
    /// per block ([`DiffuseHits::push_triangle_run`]), the same entries as one at a time.
    #[inline(always)]
    fn flat_diffuse_hits(
        &self,
        rays: RaySlice<'_>,
        index: &[usize],
        hits: &HitLanes,
        diffuse: &mut DiffuseHits,
        spheres: &mut SphereHits,
        rest: &mut Vec<u32>,
    ) {
        let mut slot = 0;
        while slot < hits.len() {
            // Most hits of a glass or textured mesh are neither: one small table says so.
            let route = match hits.prim[slot] {
                HitLanes::NONE => HitRoute::Other,
                prim => self.routes.hit[prim as usize],
            };
            if route == HitRoute::Other {
                rest.push(slot as u32);
                slot += 1;
                continue;
            }
            let flat = hits.get(slot).and_then(|hit| {
                let shape = self.scene.prim_shape[hit.prim as usize] as usize;
                match (
                    self.routes.shape[shape],
                    &self.scene.primitives[hit.prim as usize],
                ) {
                    (ShapeRoute::FlatDiffuse { reflectance, flip }, Primitive::Triangle(tri)) => {
                        let n = self.scene.face_normal(hit.prim, tri);
                        Some((hit.prim, tri, reflectance, if flip { -n } else { n }))
                    }
                    (_, Primitive::Sphere(sphere)) => {
                        spheres.push(sphere, rays, slot, hit.hit.t);
                        None
                    }
                    _ => None,
                }
            });
            let Some((prim, tri, reflectance, n)) = flat else {
                rest.push(slot as u32);
                slot += 1;
                continue;
            };
            let mut end = slot + 1;
            while end < hits.len() && hits.prim[end] == prim {
                end += 1;
            }
            let run = slot..end;
            if run.len() >= MIN_RUN {
                diffuse.push_triangle_run(tri, reflectance, n, rays, index, hits, run);
            } else {
                for slot in run {
                    let d = Vec3::new(rays.d[0][slot], rays.d[1][slot], rays.d[2][slot]);
                    if sees_front((-d).to_array(), n.to_array()) {
                        let bary = (hits.b1[slot], hits.b2[slot]);
                        diffuse.push_triangle(index[slot] as u32, tri, bary, reflectance, n);
                    }
                }
            }
            slot = end;
        }
    }

    /// Appends the children of vertex `i` of a wave ending at `wave_end` (rays after `depth`
    /// bounces): each ray with its weight, in lobe order. A child that does not fit into the
    /// next wave ([`Whitted::with_max_wave`]) is traced at once, one ray at a time.
    #[inline(always)]
    fn add_children(
        &self,
        vertices: &mut Vec<Vertex>,
        i: usize,
        children: impl Iterator<Item = (Ray, Vec3)>,
        wave_end: usize,
        depth: u32,
        counts: &mut RayCounts,
    ) {
        let first = vertices.len();
        let mut n = 0;
        for (next, weight) in children {
            counts.specular += 1;
            if first + n - wave_end >= self.max_wave {
                // The next wave is full: this path goes on one ray at a time.
                let value = self.radiance(&next, f32::INFINITY, depth + 1, counts, &mut Unobserved);
                vertices.push(Vertex {
                    value,
                    done: true,
                    ..Vertex::new(next, weight)
                });
            } else {
                // Pushed blank, then written field by field: a whole vertex made first would
                // be stored piecewise and copied by wider loads, which the store buffer
                // cannot forward (a stall every child).
                vertices.push(Vertex::BLANK);
                let v = vertices.last_mut().expect("just pushed");
                (v.ray, v.weight) = (next, weight);
            }
            n += 1;
        }
        let v = &mut vertices[i];
        v.first = first as u32;
        v.children = n as u8;
    }

    /// Radiance arriving along `ray` after `depth` specular bounces, each decision told to
    /// `obs`.
    fn radiance<O: Observer>(
        &self,
        ray: &Ray,
        t_max: f32,
        depth: u32,
        counts: &mut RayCounts,
        obs: &mut O,
    ) -> Vec3 {
        let hit = self.accel.intersect(ray, t_max);
        obs.ray(ray, t_max, hit.as_ref());
        let Some(hit) = hit else {
            return self.scene.background.radiance(ray.d);
        };
        let mut scatter = Scatter::Black;
        let it = self.shade(ray, &hit, &mut scatter);
        obs.surface(ray, &hit, &it, &scatter);
        let mut direct = Vec3::ZERO;
        self.bsdf_terms(&it, &scatter, |_, t| {
            counts.shadow += 1;
            let blocked = self.accel.occluded(&t.shadow, t.t_max);
            obs.shadow(&t.shadow, t.t_max, blocked);
            if !blocked {
                direct += t.l;
            }
        });
        match self.lobes_to_trace(&scatter, depth, counts) {
            Some(lobes) => self.lobes(&it, lobes, direct, depth, counts, obs),
            None => direct,
        }
    }

    /// The surface at `hit`, and what its BSDF does towards the ray's origin into `scatter`.
    #[inline(always)]
    fn shade(&self, ray: &Ray, hit: &Hit, scatter: &mut Scatter) -> Interaction {
        let it = self.scene.interaction(ray, hit);
        let (bsdf, at) = self.scene.bsdf_at(&it);
        self.policy.scatter(scatter, bsdf, -ray.d, it.n_shading, at);
        it
    }

    /// The lights' terms at `it` for what its BSDF does (`emit(k, term)` for light `k`, as
    /// [`Whitted::light_terms`]); none unless it is diffuse or mixed.
    #[inline(always)]
    fn bsdf_terms(&self, it: &Interaction, scatter: &Scatter, emit: impl FnMut(usize, Term)) {
        match scatter {
            Scatter::Diffuse { reflectance, n } => {
                self.light_terms(it, |wi| diffuse_eval(*reflectance, *n, wi), emit);
            }
            Scatter::Mixed { diffuse, .. } => self.light_terms(
                it,
                |wi| diffuse_parts_eval(diffuse, wi, self.policy.fresnel()),
                emit,
            ),
            Scatter::Black | Scatter::Specular { .. } => {}
        }
    }

    /// The specular lobes to trace from a hit after `depth` bounces: every BSDF's lobes
    /// ([`Scatter::lobes`]: a dielectric's or conductor's, a plastic's coat, a blend's
    /// children's) while bounces and rays are left, else none. The one budget: every lobe kind
    /// is bounded by the same depth and ray cap, so the work estimate, which traces with a
    /// smaller depth and a cap of its own, bounds them all. A vertex's radiance is its direct
    /// light (zero unless diffuse or mixed) plus these lobes' radiance.
    #[inline(always)]
    fn lobes_to_trace<'s>(
        &self,
        scatter: &'s Scatter,
        depth: u32,
        counts: &RayCounts,
    ) -> Option<&'s [Option<SpecularLobe>]> {
        let lobes = scatter.lobes();
        (!lobes.is_empty() && depth < self.max_depth && counts.total() < self.ray_cap)
            .then_some(lobes)
    }

    /// `l` plus each non-zero lobe's weight times the radiance it brings, in lobe order.
    #[inline(always)]
    fn lobes<O: Observer>(
        &self,
        it: &Interaction,
        lobes: &[Option<SpecularLobe>],
        mut l: Vec3,
        depth: u32,
        counts: &mut RayCounts,
        obs: &mut O,
    ) -> Vec3 {
        for lobe in lobes.iter().flatten() {
            if lobe.weight == Vec3::ZERO {
                continue;
            }
            let o = self.policy.spawn_origin(it, lobe.wi);
            let next = Ray::new(o, lobe.wi);
            counts.specular += 1;
            obs.enter(it, lobe);
            l += lobe.weight * self.radiance(&next, f32::INFINITY, depth + 1, counts, obs);
            obs.leave();
        }
        l
    }

    /// Each delta light's term at `it`, with the shadow ray that decides it: `emit(k, term)`
    /// for light `k`, in light order, for the lights on the lit side with a non-zero BSDF
    /// value (`f(wi)`, the BSDF value times the cosine towards the light).
    #[inline(always)]
    fn light_terms(
        &self,
        it: &Interaction,
        f: impl Fn(Vec3) -> Vec3,
        mut emit: impl FnMut(usize, Term),
    ) {
        let mut origins = SpawnCache::default();
        for (k, light) in self.scene.lights.iter().enumerate() {
            if let Some(term) = self.light_term(light, it, &f, &mut origins) {
                emit(k, term);
            }
        }
    }

    /// One light's term at `it` for `f` (as [`Whitted::light_terms`]), with `origins` the
    /// spawn origins computed at `it` so far.
    #[inline(always)]
    fn light_term(
        &self,
        light: &Light,
        it: &Interaction,
        f: impl Fn(Vec3) -> Vec3,
        origins: &mut SpawnCache,
    ) -> Option<Term> {
        let inc = light.incident(it.p, &self.policy)?;
        let f = f(inc.wi);
        if f == Vec3::ZERO {
            return None;
        }
        let o = self.policy.spawn_origin_cached(it, inc.wi, origins);
        let (shadow, t_max) = match inc.shadow {
            ShadowEnd::At(p) => (Ray::new(o, p - o), 1.0),
            ShadowEnd::Infinity => (Ray::new(o, inc.wi), f32::INFINITY),
        };
        let l = match inc.arriving {
            Arriving::Intensity { intensity, dist2 } => Vec3::from(intensity_term(
                f.to_array(),
                intensity.to_array(),
                self.policy.falloff(dist2),
            )),
            Arriving::Irradiance(e) => f * e,
        };
        Some(Term { l, shadow, t_max })
    }

    /// The light terms of the diffuse hits a wave deferred (under the lane kernels' policy,
    /// [`route`]), light by light into `batch`, each by its light's route: a point light's
    /// many hits at a time ([`lanes::point_terms`]), any other light's one hit at a time.
    fn deferred_terms(&self, hits: &DiffuseHits, batch: &mut Batch) {
        let lights = self.scene.lights.iter().zip(&self.routes.light);
        for ((light, &route), out) in lights.zip(&mut batch.by_light) {
            match (light, route) {
                (Light::Point(point), LightRoute::PointLanes) => {
                    lanes::point_terms(point, hits, out);
                }
                _ => {
                    for h in hits.iter() {
                        let f = |wi| diffuse_eval(h.reflectance, h.n, wi);
                        let mut origins = SpawnCache::default();
                        if let Some(term) = self.light_term(light, &h.it, f, &mut origins) {
                            out.push(h.vertex as usize, term);
                        }
                    }
                }
            }
        }
    }
}

/// Camera rays whose path trees are traced together by [`Whitted::camera_radiance_many`].
const BATCH: usize = 64;
/// The most rays of one bounce traced together; the paths past it go on one ray at a time.
const MAX_WAVE: usize = 4096;
/// The most specular lobes a BSDF has.
const MAX_CHILDREN: usize = if MAX_LOBES > 2 { MAX_LOBES } else { 2 };

/// A light's contribution at a hit, added if its shadow ray is not blocked.
#[derive(Clone, Copy, Debug)]
struct Term {
    l: Vec3,
    shadow: Ray,
    t_max: f32,
}

/// A vertex of a path tree: the ray that reaches it, and, once traced, its radiance.
#[derive(Clone, Copy, Debug)]
struct Vertex {
    /// The ray, for the vertices after the first wave (a camera ray stays in the wave's
    /// `PathTrees::rays`).
    ray: Ray,
    /// The radiance arriving along the vertex's ray: the background, or a surface's direct
    /// light, then, once the children are summed, everything.
    value: Vec3,
    /// The weight of this vertex's radiance in its parent's (its lobe's; unused for a camera
    /// ray's vertex).
    weight: Vec3,
    /// Traced already (one ray at a time), not by a wave.
    done: bool,
    /// The children: `children` of them from index `first`, in lobe order.
    children: u8,
    first: u32,
}

impl Vertex {
    /// A vertex with no ray (a camera ray's, which stays in `PathTrees::rays`) and no weight.
    const BLANK: Self = Self {
        ray: Ray {
            o: Vec3::ZERO,
            d: Vec3::ZERO,
        },
        value: Vec3::ZERO,
        weight: Vec3::ZERO,
        done: false,
        children: 0,
        first: 0,
    };

    fn new(ray: Ray, weight: Vec3) -> Self {
        Self {
            ray,
            value: Vec3::ZERO,
            weight,
            done: false,
            children: 0,
            first: 0,
        }
    }
}

/// The octant of `d`: bit `a` set where `d[a]` has its sign bit.
#[inline(always)]
fn octant(d: Vec3) -> usize {
    usize::from(d.x.is_sign_negative())
        | usize::from(d.y.is_sign_negative()) << 1
        | usize::from(d.z.is_sign_negative()) << 2
}

/// The vertices of `wave` not traced yet into `out`, by the octant of their ray's direction,
/// in index order within an octant (a counting sort; traced ones go to a ninth group, dropped).
fn sort_by_octant(vertices: &[Vertex], wave: std::ops::Range<usize>, out: &mut Vec<usize>) {
    let group = |v: &Vertex| if v.done { 8 } else { octant(v.ray.d) };
    let mut start = [0usize; 10];
    for v in &vertices[wave.clone()] {
        start[group(v) + 1] += 1;
    }
    for g in 0..9 {
        start[g + 1] += start[g];
    }
    out.clear();
    out.resize(wave.len(), 0);
    for i in wave {
        let g = group(&vertices[i]);
        out[start[g]] = i;
        start[g] += 1;
    }
    out.truncate(start[7]);
}

/// The path trees of one batch of camera rays, breadth first: every child after its parent,
/// each bounce's vertices side by side (a wave); and the buffers a wave reuses. Kept from call
/// to call of [`Whitted::camera_radiance_many`].
#[derive(Debug, Default)]
pub struct PathTrees {
    vertices: Vec<Vertex>,
    /// The rays of the wave being traced, in the order of `index`, with their `t_max`.
    rays: RayLanes,
    t_max: Vec<f32>,
    /// The vertices of the wave being traced, in the order their rays are traced.
    index: Vec<usize>,
    hits: HitLanes,
    lights: Batch,
    diffuse: DiffuseHits,
    glass: DielectricHits,
    glass_lobes: Vec<GlassLobes>,
    spheres: SphereHits,
    /// The slots of the wave's hits (and misses) shaded one at a time.
    rest: Vec<u32>,
}

impl PathTrees {
    /// The first wave: `rays` with `t_max`, traced in their order.
    fn start(&mut self, rays: RaySlice<'_>, t_max: &[f32]) {
        self.vertices.clear();
        self.vertices.resize(rays.len(), Vertex::BLANK);
        self.index.clear();
        self.index.extend(0..rays.len());
        self.rays.clear();
        for a in 0..3 {
            self.rays.o[a].extend_from_slice(rays.o[a]);
            self.rays.d[a].extend_from_slice(rays.d[a]);
        }
        self.t_max.clear();
        self.t_max.extend_from_slice(t_max);
    }
}

/// The light terms of a wave's hits and their shadow rays, light by light.
#[derive(Debug, Default)]
struct Batch {
    by_light: Vec<LightTerms>,
}

/// One light's terms at a wave's hits, in vertex order: each term's vertex and value, and its
/// shadow ray.
#[derive(Debug, Default)]
struct LightTerms {
    /// Each term's vertex, and its value coordinate by coordinate.
    vertex: Vec<u32>,
    l: [Vec<f32>; 3],
    rays: RayLanes,
    t_max: Vec<f32>,
    blocked: Vec<bool>,
}

impl Batch {
    fn clear(&mut self, lights: usize) {
        self.by_light.resize_with(lights, LightTerms::default);
        for v in &mut self.by_light {
            v.vertex.clear();
            v.l.iter_mut().for_each(Vec::clear);
            v.rays.clear();
            v.t_max.clear();
        }
    }

    #[inline(always)]
    fn push(&mut self, light: usize, vertex: usize, term: Term) {
        self.by_light[light].push(vertex, term);
    }
}

impl LightTerms {
    #[inline(always)]
    fn push(&mut self, vertex: usize, term: Term) {
        self.vertex.push(vertex as u32);
        for a in 0..3 {
            self.l[a].push(term.l[a]);
        }
        self.rays.push(term.shadow);
        self.t_max.push(term.t_max);
    }
}
