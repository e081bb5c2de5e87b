//! Wavefront OBJ meshes for the `obj` shape, read with `tobj` and shaded as Mitsuba 3 does.
//!
//! Conventions (Mitsuba 3.9.1, `src/shapes/obj.cpp`, `src/render/mesh.cpp`):
//! - The whole file is one mesh: `o`, `g`, `usemtl` and `mtllib` are ignored, and so are `l`
//!   (line) and `p` (point) elements and faces with fewer than three corners. Polygons are
//!   split into fans `(v0, v(i−1), v(i))`.
//! - A mesh vertex is one distinct `v/vt/vn` triple, so vertex normals are only shared between
//!   faces that name the same triple.
//! - A file is read and parsed once ([`ObjFile`]), however many shapes name it; each bakes
//!   its own transform. Its `v` lines and triangles are counted from its lines against the
//!   primitive limit before it is parsed.
//! - Positions are parsed as f64. A file whose coordinates lie near its own origin (the rule of
//!   [`super::anchor::choose`]) is used at f32 precision, as Mitsuba (which parses OBJ numbers
//!   as `float`) and refray always read it; a file far from its origin (survey coordinates)
//!   keeps its f64 values for the scene's anchor. Normals and texture coordinates are f32.
//! - Positions are transformed by `to_world`; normals from the file by its inverse transpose,
//!   then normalised. The geometric normal is the face normal `(p1 − p0) × (p2 − p0)` of the
//!   *world-space* triangle and is never flipped to agree with the shading normal (so a mirroring
//!   `to_world` turns face normals but not file normals, exactly as in Mitsuba).
//! - Without `face_normals` and without normals in the file, vertex normals are computed after
//!   the transform, as the sum of the adjacent unit face normals weighted by the face's angle at
//!   the vertex (Thürmer & Wüthrich 1998, Mitsuba's `recompute_vertex_normals`); degenerate
//!   faces contribute nothing, and a vertex whose sum is zero gets Mitsuba's placeholder (1,0,0).
//! - `face_normals = true` discards vertex normals and shades with the face normal.
//! - Texture coordinates (`vt`) are per corner; with `flip_tex_coords` (Mitsuba's default)
//!   v becomes 1 − v. A file whose faces name `vt` for some corners and not for others is
//!   refused.

use std::collections::HashMap;
use std::io::Cursor;
use std::path::Path;

use glam::{DMat4, DVec2, DVec3, Vec2, Vec3};

use super::anchor::{self, Bounds};
use super::error::echo;
use super::transform::normal_matrix;

/// The world-space triangles of one OBJ file and, unless face normals are used, their
/// per-corner unit shading normals.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjMesh {
    pub triangles: Vec<[Vec3; 3]>,
    pub vertex_normals: Option<Vec<[Vec3; 3]>>,
    /// Per-corner texture coordinates, when the file has them.
    pub vertex_uvs: Option<Vec<[Vec2; 3]>>,
}

/// Why an OBJ file could not be used.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ObjError {
    /// The file could not be read.
    Io(String),
    /// The file was read but its contents are unusable.
    Invalid(String),
}

/// Loads `path` as Mitsuba's `obj` shape with the given `face_normals`, placed by its own
/// `to_world` and then, for a member of a shapegroup, its instance's (identity otherwise).
/// Missing vertex normals are computed where Mitsuba computes them, in the shape's space (a
/// group's), and turned by the instance's inverse transpose, so that a mirroring instance
/// does not turn them inside out.
pub fn load_obj(
    path: &Path,
    matrices: (&DMat4, &DMat4),
    face_normals: bool,
    flip_tex_coords: bool,
) -> Result<ObjMesh, ObjError> {
    let max = crate::limits::DEFAULT_MAX_PRIMITIVES;
    load_obj_within(path, matrices, face_normals, flip_tex_coords, max)
}

/// [`load_obj`], refusing a file of more than `max_elements` `v` lines or triangles
/// ([`ObjFile::read`]).
pub fn load_obj_within(
    path: &Path,
    matrices: (&DMat4, &DMat4),
    face_normals: bool,
    flip_tex_coords: bool,
    max_elements: u64,
) -> Result<ObjMesh, ObjError> {
    ObjFile::read(path, max_elements)?.bake(path, matrices, face_normals, flip_tex_coords)
}

/// An OBJ file read and parsed, before any transform: what every shape that names it is
/// built from ([`ObjFile::bake`]), so that a scene reads each file once.
#[derive(Clone, Debug)]
pub struct ObjFile {
    models: Vec<tobj::Model>,
    has_file_normals: bool,
    corner_without_normal: bool,
    /// The box of its positions as written (every `v` line), in f64.
    pub bounds: Bounds,
    /// The triangles its faces split into.
    pub triangles: u64,
}

impl ObjFile {
    /// Reads and parses `path`, refusing a file of more than `max_elements` `v` lines or
    /// triangles (counted from its lines, before it is parsed into memory: the scene's
    /// primitive limit).
    ///
    /// # Errors
    /// If the file cannot be read, holds invalid lines or is past the limit.
    pub fn read(path: &Path, max_elements: u64) -> Result<Self, ObjError> {
        let bytes = crate::limits::read_bounded(path, crate::limits::MAX_MESH_FILE_BYTES)
            .map_err(|e| ObjError::Io(format!("cannot read OBJ file {}: {e}", path.display())))?;
        let text = String::from_utf8_lossy(&bytes);
        let (vertices, triangles) =
            check_lines(&text).map_err(|e| ObjError::Invalid(format!("{}:{e}", path.display())))?;
        for (count, what) in [(vertices, "vertices (v lines)"), (triangles, "triangles")] {
            if count > max_elements {
                return Err(ObjError::Invalid(format!(
                    "OBJ file {} has {count} {what}, more than the limit of {max_elements} \
                     (--max-primitives raises it)",
                    path.display()
                )));
            }
        }
        let (filtered, has_file_normals, corner_without_normal) = filter_lines(&text);
        let options = tobj::LoadOptions {
            single_index: false,
            triangulate: true,
            ignore_points: true,
            ignore_lines: true,
        };
        let (models, _materials) = tobj::load_obj_buf(&mut Cursor::new(filtered), &options, |_| {
            Err(tobj::LoadError::OpenFileFailed)
        })
        .map_err(|e| ObjError::Invalid(format!("cannot parse OBJ file {}: {e}", path.display())))?;
        let bounds = Bounds::of(
            models
                .iter()
                .flat_map(|m| m.mesh.positions.chunks_exact(3))
                .map(|p| DVec3::new(p[0], p[1], p[2])),
        );
        Ok(Self {
            models,
            has_file_normals,
            corner_without_normal,
            bounds,
            triangles,
        })
    }

    /// The file as Mitsuba's `obj` shape with the given `face_normals` and
    /// `flip_tex_coords`, placed by its own `to_world` and then its instance's ([`load_obj`]).
    ///
    /// # Errors
    /// If the file's data cannot make that shape (missing elements, non-finite values, no
    /// faces).
    pub fn bake(
        &self,
        path: &Path,
        (own, world_from_group): (&DMat4, &DMat4),
        face_normals: bool,
        flip_tex_coords: bool,
    ) -> Result<ObjMesh, ObjError> {
        if self.has_file_normals && !face_normals && self.corner_without_normal {
            return Err(ObjError::Invalid(
                "some face corners have normals (v//vn) and others do not; give every corner a normal or none"
                    .into(),
            ));
        }
        let models = &self.models;
        bake(
            path,
            models,
            (own, world_from_group),
            face_normals,
            flip_tex_coords,
        )
    }
}

fn bake(
    path: &Path,
    models: &[tobj::Model],
    (own, world_from_group): (&DMat4, &DMat4),
    face_normals: bool,
    flip_tex_coords: bool,
) -> Result<ObjMesh, ObjError> {
    let to_world = &(*world_from_group * *own);
    let instanced = *world_from_group != DMat4::IDENTITY;
    let n_matrix = normal_matrix(to_world);
    let mut triangles = Vec::new();
    // Per corner: the index of its distinct mesh vertex and its normal from the file (if any).
    let mut corner_vertex = Vec::new();
    let mut corner_normal = Vec::new();
    let mut corner_uv: Vec<Vec2> = Vec::new();
    let mut corners_without_uv = 0usize;
    let mut vertex_ids: HashMap<(usize, u32, u32, u32), u32> = HashMap::new();
    let mut vertex_pos: Vec<Vec3> = Vec::new();
    // In group space, for the missing normals of an instanced mesh.
    let mut group_pos: Vec<Vec3> = Vec::new();

    // The positions are parsed in f64. A file whose coordinates lie near its own origin
    // (relative to its extent, the anchor's rule) is used at f32 precision, as Mitsuba reads
    // every OBJ and as refray always did, so such files keep their bits; one far out (a
    // survey in UTM coordinates) keeps its f64 values for the scene's anchor.
    let file_bounds = Bounds::of(
        models
            .iter()
            .flat_map(|m| m.mesh.positions.chunks_exact(3))
            .map(|p| DVec3::new(p[0], p[1], p[2])),
    );
    let f32_input = anchor::choose(&file_bounds) == DVec3::ZERO;
    let read = |v: f64| if f32_input { f64::from(v as f32) } else { v };
    for (model_index, model) in models.iter().enumerate() {
        let mesh = &model.mesh;
        let file = |p: &[f64]| DVec3::new(read(p[0]), read(p[1]), read(p[2]));
        let world: Vec<Vec3> = mesh
            .positions
            .chunks_exact(3)
            .map(|p| to_world.transform_point3(file(p)).as_vec3())
            .collect();
        if world.iter().any(|p| !p.is_finite()) {
            return Err(ObjError::Invalid(
                "mesh contains invalid (non-finite) vertex positions".into(),
            ));
        }
        let normals: Vec<Vec3> = if face_normals {
            Vec::new()
        } else {
            let mut normals = Vec::with_capacity(mesh.normals.len() / 3);
            for n in mesh.normals.chunks_exact(3) {
                // Directions at f32 precision, as Mitsuba reads them.
                let n = DVec3::new(n[0], n[1], n[2]).as_vec3().as_dvec3();
                let n = (n_matrix * n).normalize();
                if !n.is_finite() {
                    return Err(ObjError::Invalid(
                        "mesh contains invalid vertex normal data (a zero or non-finite vn)".into(),
                    ));
                }
                normals.push(n.as_vec3());
            }
            normals
        };
        let index = |list: &[u32], i: usize| list.get(i).copied().unwrap_or(u32::MAX);
        for tri in 0..mesh.indices.len() / 3 {
            let mut p = [Vec3::ZERO; 3];
            for (k, corner) in p.iter_mut().enumerate() {
                let c = 3 * tri + k;
                let v = mesh.indices[c];
                let pos = *world
                    .get(v as usize)
                    .ok_or_else(|| ObjError::Invalid("face refers to a missing vertex".into()))?;
                *corner = pos;
                let key = (
                    model_index,
                    v,
                    index(&mesh.texcoord_indices, c),
                    index(&mesh.normal_indices, c),
                );
                let next = vertex_pos.len() as u32;
                let id = *vertex_ids.entry(key).or_insert(next);
                if id == next {
                    vertex_pos.push(pos);
                    if instanced {
                        let p = mesh.positions.get(3 * v as usize..3 * v as usize + 3);
                        group_pos.push(
                            p.map_or(Vec3::ZERO, |p| own.transform_point3(file(p)).as_vec3()),
                        );
                    }
                }
                corner_vertex.push(id);
                if !normals.is_empty() {
                    let n = normals
                        .get(index(&mesh.normal_indices, c) as usize)
                        .ok_or_else(|| {
                            ObjError::Invalid("face refers to a missing normal".into())
                        })?;
                    corner_normal.push(*n);
                }
                match mesh.texcoord_indices.get(c) {
                    Some(&t) => {
                        let t = t as usize;
                        let Some(uv) = mesh.texcoords.get(2 * t..2 * t + 2) else {
                            return Err(ObjError::Invalid(
                                "face refers to a missing texture coordinate".into(),
                            ));
                        };
                        let (u, v) = (f64::from(uv[0] as f32), f64::from(uv[1] as f32));
                        let v = if flip_tex_coords { 1.0 - v } else { v };
                        corner_uv.push(DVec2::new(u, v).as_vec2());
                    }
                    None => corners_without_uv += 1,
                }
            }
            triangles.push(p);
        }
    }
    if triangles.is_empty() {
        return Err(ObjError::Invalid(format!(
            "OBJ file {} has no faces",
            path.display()
        )));
    }

    if !corner_uv.is_empty() && corners_without_uv > 0 {
        return Err(ObjError::Invalid(
            "some face corners have texture coordinates (v/vt) and others do not; give every corner one or none"
                .into(),
        ));
    }
    let vertex_uvs = (!corner_uv.is_empty()).then(|| {
        corner_uv
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect()
    });
    let vertex_normals = if face_normals {
        None
    } else if !corner_normal.is_empty() {
        Some(
            corner_normal
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
        )
    } else {
        let per_vertex = if instanced {
            let nm = normal_matrix(world_from_group);
            angle_weighted_normals(&group_pos, &corner_vertex)
                .into_iter()
                .map(|n| (nm * n.as_dvec3()).normalize().as_vec3())
                .collect()
        } else {
            angle_weighted_normals(&vertex_pos, &corner_vertex)
        };
        Some(
            corner_vertex
                .chunks_exact(3)
                .map(|c| {
                    [
                        per_vertex[c[0] as usize],
                        per_vertex[c[1] as usize],
                        per_vertex[c[2] as usize],
                    ]
                })
                .collect(),
        )
    };
    Ok(ObjMesh {
        triangles,
        vertex_normals,
        vertex_uvs,
    })
}

/// Drops the lines Mitsuba ignores but `tobj` would act on (objects, groups, materials, line
/// elements), and reports whether the file has `vn` lines and whether some face corner lacks a
/// normal index.
fn filter_lines(text: &str) -> (String, bool, bool) {
    let mut out = String::with_capacity(text.len());
    let (mut has_normals, mut corner_without_normal) = (false, false);
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("o" | "g" | "usemtl" | "mtllib" | "l") => continue,
            Some("vn") => has_normals = true,
            Some("f") => {
                corner_without_normal |=
                    words.any(|w| w.split('/').nth(2).is_none_or(str::is_empty));
            }
            _ => {}
        }
        out.push_str(line);
        out.push('\n');
    }
    (out, has_normals, corner_without_normal)
}

/// Checks what `tobj` would report without a line: every `v`/`vn`/`vt` number and every face
/// index, which must name an existing element (1-based; negative counts back from the last one
/// read so far). Errors read `LINE: what was wrong`. Returns the number of `v` lines and the
/// triangles the faces split into.
fn check_lines(text: &str) -> Result<(u64, u64), String> {
    let count = |tag: &str| {
        text.lines()
            .filter(|l| l.split_whitespace().next() == Some(tag))
            .count()
    };
    let totals = [count("v"), count("vt"), count("vn")];
    let mut seen = [0usize; 3];
    let mut triangles = 0u64;
    const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let mut words = line.split_whitespace();
        let tag = words.next();
        let element = match tag {
            Some("v") => Some((0, 3)),
            Some("vt") => Some((1, 1)),
            Some("vn") => Some((2, 3)),
            _ => None,
        };
        if let Some((kind, needed)) = element {
            let values: Vec<&str> = words.collect();
            if values.len() < needed {
                return Err(format!(
                    "{line_no}: a {} needs {needed} numbers, found {}",
                    KINDS[kind],
                    values.len()
                ));
            }
            if let Some(bad) = values.iter().find(|w| w.parse::<f32>().is_err()) {
                return Err(format!("{line_no}: \"{}\" is not a number", echo(bad)));
            }
            seen[kind] += 1;
            continue;
        }
        if tag != Some("f") {
            continue;
        }
        let words: Vec<&str> = words.collect();
        triangles += (words.len() as u64).saturating_sub(2);
        for corner in words {
            for (kind, part) in corner.split('/').enumerate() {
                if kind >= 3 {
                    return Err(format!(
                        "{line_no}: face corner \"{}\" has more than v/vt/vn",
                        echo(corner)
                    ));
                }
                if part.is_empty() && kind > 0 {
                    continue;
                }
                let index: i64 = part.parse().map_err(|_| {
                    format!(
                        "{line_no}: face corner \"{}\": \"{}\" is not an index",
                        echo(corner),
                        echo(part)
                    )
                })?;
                let ok = match index {
                    0 => false,
                    i if i > 0 => i as usize <= totals[kind],
                    i => i.unsigned_abs() as usize <= seen[kind],
                };
                if !ok {
                    return Err(format!(
                        "{line_no}: face {} index {index} refers to no {} (the file has {} {}s; \
                         indices start at 1, negative ones count back from the last read)",
                        KINDS[kind], KINDS[kind], totals[kind], KINDS[kind]
                    ));
                }
            }
        }
    }
    Ok((totals[0] as u64, triangles))
}

/// The angle between two unit vectors, accurate near 0 and π (Mitsuba's `unit_angle`).
fn unit_angle(a: DVec3, b: DVec3) -> f64 {
    if a.dot(b) < 0.0 {
        std::f64::consts::PI - 2.0 * ((a + b).length() / 2.0).min(1.0).asin()
    } else {
        2.0 * ((a - b).length() / 2.0).min(1.0).asin()
    }
}

/// Mitsuba's vertex normals: Σ (unit face normal × face angle at the vertex), normalised.
pub(crate) fn angle_weighted_normals(positions: &[Vec3], corners: &[u32]) -> Vec<Vec3> {
    let mut sums = vec![DVec3::ZERO; positions.len()];
    for f in corners.chunks_exact(3) {
        let v = [0, 1, 2].map(|k| positions[f[k] as usize].as_dvec3());
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        let len2 = n.length_squared();
        if len2 <= 0.0 || len2.is_nan() {
            continue;
        }
        let n = n / len2.sqrt();
        for k in 0..3 {
            let e1 = (v[(k + 1) % 3] - v[k]).normalize();
            let e2 = (v[(k + 2) % 3] - v[k]).normalize();
            sums[f[k] as usize] += n * unit_angle(e1, e2);
        }
    }
    sums.iter()
        .map(|s| {
            let len = s.length();
            if len != 0.0 {
                (*s / len).as_vec3()
            } else {
                Vec3::X
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_angle_corner_weights() {
        // Two faces meet at the origin: a right angle in the xy-plane (normal +z) and a
        // 45° wedge in the xz-plane (normal +y). The vertex normal weighs them 90 : 45.
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 0.0, 1.0)];
        let corners = [0, 1, 2, 0, 3, 1];
        let n = angle_weighted_normals(&p, &corners);
        let expected = (DVec3::Z * 2.0 + DVec3::Y).normalize().as_vec3();
        assert!((n[0] - expected).length() < 1e-6, "{:?}", n[0]);
    }

    #[test]
    fn bad_indices_and_numbers_name_their_line() {
        let faces: String = (0..250).map(|_| "f 1 2 3\n").collect();
        let text = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\n{faces}f 1 2 4\n");
        let e = check_lines(&text).unwrap_err();
        assert!(
            e.starts_with("254: face vertex index 4 refers to no vertex (the file has 3"),
            "{e}"
        );
        assert!(
            check_lines("v 0 0 0\nf -2 1 1\n")
                .unwrap_err()
                .starts_with("2: face vertex index -2")
        );
        assert!(
            check_lines("v 0 0 0\nf 0 1 1\n")
                .unwrap_err()
                .starts_with("2: face vertex index 0")
        );
        assert!(
            check_lines("v 0 0 0\nvn 0 0 1\nf 1//2 1//1 1//1\n")
                .unwrap_err()
                .starts_with("3: face normal index 2")
        );
        assert_eq!(
            check_lines("v 0 zero 0\n").unwrap_err(),
            "1: \"zero\" is not a number"
        );
        assert!(
            check_lines("v 0 0\n")
                .unwrap_err()
                .starts_with("1: a vertex needs 3 numbers")
        );
        assert!(check_lines("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2 -1\n").is_err());
        check_lines("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 -1/-1\nf 1 2 3\n").unwrap();
    }

    #[test]
    fn filter_drops_groups_and_detects_missing_normals() {
        let (out, has_n, missing) = filter_lines("g a\nv 0 0 0\nvn 0 0 1\nf 1//1 1 1//1\nl 1 2\n");
        assert_eq!(out, "v 0 0 0\nvn 0 0 1\nf 1//1 1 1//1\n");
        assert!(has_n && missing);
    }
}
