//! Triangle meshes of YCB objects: a small Wavefront OBJ reader and V-HACD convex decomposition.
//!
//! YCB ships each object as `textured_simple.obj`, a closed triangle mesh in metres. Rapier can only
//! simulate dynamic bodies made of convex pieces, so the mesh is read with [`load_obj`] /
//! [`parse_obj`] and split into convex parts with [`convex_decomposition`]; the parts are meant to
//! be put in a compound collider at the identity pose (their vertices are in the mesh frame).
//!
//! The reader only understands what a triangle mesh needs (`v` and `f`); texture coordinates,
//! normals, groups and materials are skipped, because collision and depth rendering do not use them.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use parry3d::math::Vector;
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::{VHACD, VHACDParameters};
use parry3d::transformation::voxelization::VoxelSet;

/// A triangle mesh as read from an OBJ file.
#[derive(Debug, Clone, PartialEq)]
pub struct TriMeshData {
    /// Vertex positions, in file order (so OBJ index `i` is `vertices[i - 1]`).
    pub vertices: Vec<Vector>,
    /// Triangles as indices into `vertices`; none of them repeats an index.
    pub indices: Vec<[u32; 3]>,
    /// The file the mesh came from, kept so that later errors can name it.
    pub source: PathBuf,
}

/// Why a mesh could not be read or decomposed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshError {
    /// The file could not be read.
    #[error("cannot read mesh file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system reported.
        source: std::io::Error,
    },
    /// A line of the OBJ file is malformed.
    #[error("{}:{line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The offending line, 1-based.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// The file has no vertices, or no face that is not degenerate.
    #[error("mesh file {} has no vertices or no non-degenerate triangles", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The mesh could not be split into convex parts.
    #[error("convex decomposition of mesh {} failed: {message}", path.display())]
    Decomposition {
        /// The file the mesh came from ([`TriMeshData::source`]).
        path: PathBuf,
        /// Why it failed.
        message: String,
    },
}

/// Reads and parses the OBJ file at `path` (see [`parse_obj`]).
pub fn load_obj(path: &Path) -> Result<TriMeshData, MeshError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| MeshError::Io { path: path.to_path_buf(), source })?;
    parse_obj(&text, path)
}

/// Parses the text of a Wavefront OBJ file holding a polygon mesh.
///
/// Understood: `v x y z [w]` (extra values such as `w` or vertex colours are parsed but unused),
/// `f` with `i`, `i/t`, `i//n` or `i/t/n` references, negative (relative) indices, and faces with
/// more than three vertices, which are split as a fan around their first vertex (OBJ polygons are
/// meant to be convex). `#` starts a comment; every other statement is ignored.
///
/// Triangles that repeat a vertex index (e.g. from a fan over a degenerate polygon) are dropped.
/// `source` is only used to name the file in errors and is stored in [`TriMeshData::source`].
pub fn parse_obj(text: &str, source: &Path) -> Result<TriMeshData, MeshError> {
    let parse_error =
        |line: usize, message: String| MeshError::Parse { path: source.to_path_buf(), line, message };
    // Some Windows tools write a byte-order mark, which would otherwise hide the first statement.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);

    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    let mut polygon = Vec::new();
    for (line_index, raw_line) in text.lines().enumerate() {
        let line_number = line_index + 1;
        let line = raw_line.find('#').map_or(raw_line, |comment| &raw_line[..comment]);
        let mut tokens = line.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let vertex = parse_vertex(tokens).map_err(|message| parse_error(line_number, message))?;
                vertices.push(vertex);
            }
            Some("f") => {
                polygon.clear();
                for token in tokens {
                    let index = resolve_index(token, vertices.len())
                        .map_err(|message| parse_error(line_number, message))?;
                    polygon.push(index);
                }
                if polygon.len() < 3 {
                    let message = format!("face has {} vertices, at least 3 are needed", polygon.len());
                    return Err(parse_error(line_number, message));
                }
                let first = polygon[0];
                for pair in polygon[1..].windows(2) {
                    let triangle = [first, pair[0], pair[1]];
                    if triangle[0] != triangle[1] && triangle[1] != triangle[2] && triangle[0] != triangle[2]
                    {
                        indices.push(triangle);
                    }
                }
            }
            _ => {}
        }
    }

    if vertices.is_empty() || indices.is_empty() {
        return Err(MeshError::Empty { path: source.to_path_buf() });
    }
    Ok(TriMeshData { vertices, indices, source: source.to_path_buf() })
}

/// Parses the values after `v`; the message of an error does not carry the line (the caller adds it).
fn parse_vertex<'a>(tokens: impl Iterator<Item = &'a str>) -> Result<Vector, String> {
    let mut coordinates = [0.0_f32; 3];
    let mut count = 0;
    for token in tokens {
        let value: f32 = token.parse().map_err(|_| format!("vertex coordinate `{token}` is not a number"))?;
        if count < 3 {
            // Rust parses "nan" and "inf", and values beyond f32 range become infinite.
            if !value.is_finite() {
                return Err(format!("vertex coordinate `{token}` is not finite"));
            }
            coordinates[count] = value;
        }
        count += 1;
    }
    if count < 3 {
        return Err(format!("vertex has {count} coordinates, at least 3 are needed"));
    }
    Ok(Vector::new(coordinates[0], coordinates[1], coordinates[2]))
}

/// Turns one face reference (`i`, `i/t`, `i//n`, `i/t/n`) into a 0-based vertex index.
///
/// Indices are checked against the vertices defined so far, as the OBJ format requires
/// references to earlier vertices; this is also what negative indices are relative to.
fn resolve_index(token: &str, vertex_count: usize) -> Result<u32, String> {
    let index_text = token.split('/').next().unwrap_or(token);
    let index: i64 = index_text
        .parse()
        .map_err(|_| format!("face vertex `{token}` does not start with an integer index"))?;
    let count = vertex_count as u64;
    let resolved = if index > 0 {
        let index = index.unsigned_abs();
        if index > count {
            return Err(format!(
                "vertex index {index} is out of range: {vertex_count} vertices are defined before this line"
            ));
        }
        index - 1
    } else if index < 0 {
        let back = index.unsigned_abs();
        if back > count {
            return Err(format!(
                "relative vertex index {index} is out of range: {vertex_count} vertices are defined before \
                 this line"
            ));
        }
        count - back
    } else {
        return Err("vertex index 0 is invalid: OBJ indices start at 1".to_string());
    };
    u32::try_from(resolved).map_err(|_| format!("vertex index {index} does not fit in 32 bits"))
}

/// The axis-aligned bounding box `(min, max)` of all the mesh's vertices.
///
/// A mesh without vertices (which [`parse_obj`] never returns) gives `(0, 0)`.
pub fn mesh_aabb(mesh: &TriMeshData) -> (Vector, Vector) {
    let Some(&first) = mesh.vertices.first() else {
        return (Vector::ZERO, Vector::ZERO);
    };
    mesh.vertices.iter().fold((first, first), |(min, max), &v| (min.min(v), max.max(v)))
}

/// The V-HACD settings used by [`convex_decomposition`].
///
/// - `resolution: 64`: voxels along the longest side of the mesh's box, i.e. 0.8–4.7 mm voxels
///   for YCB objects of 5–30 cm. Finer grids cost cubically more time and barely change grasp-scale
///   contact; coarser ones merge the handles and rims that make objects like mugs concave.
/// - `concavity: 0.01`: a part is split further while its hull exceeds its voxel volume by more
///   than 1 % of the volume of the whole mesh's hull (V-HACD normalises it, so it does not depend on
///   the object's size).
/// - `max_convex_hulls: 16`: enough for the most concave YCB items (mug, drill, clamps) while
///   keeping the number of collision pairs per object small for the physics step.
/// - Everything else (plane and hull downsampling 4, flood fill without cavity detection,
///   approximate hulls while searching) is parry's default.
fn decomposition_parameters() -> VHACDParameters {
    VHACDParameters { resolution: 64, concavity: 0.01, max_convex_hulls: 16, ..VHACDParameters::default() }
}

/// Splits a closed triangle mesh into convex parts with V-HACD (parameters in
/// `decomposition_parameters`: resolution 64, concavity 0.01, at most 16 parts).
///
/// Each part is a [`ConvexPolyhedron`](parry3d::shape::ConvexPolyhedron) whose vertices are in the
/// mesh frame, so the parts go into a compound at the identity pose. A part's hull is built from
/// the mesh triangles clipped to the part's voxels, so parts follow the real surface rather than
/// the voxel staircase; parts whose hull cannot be built (flat or degenerate) fall back to the hull
/// of their voxels, and are skipped if even that fails.
///
/// The mesh is checked first (indices in range, finite coordinates, some triangle with area),
/// because parry's voxelizer asserts on such input instead of returning an error.
pub fn convex_decomposition(mesh: &TriMeshData) -> Result<Vec<SharedShape>, MeshError> {
    let failure = |message: String| MeshError::Decomposition { path: mesh.source.clone(), message };
    if mesh.vertices.is_empty() || mesh.indices.is_empty() {
        return Err(MeshError::Empty { path: mesh.source.clone() });
    }
    validate_for_decomposition(mesh).map_err(failure)?;

    // Keeping the voxel-to-triangle map lets parts be hulled from the clipped mesh surface.
    let decomposition = VHACD::decompose(&decomposition_parameters(), &mesh.vertices, &mesh.indices, true);
    let parts: Vec<SharedShape> =
        decomposition.voxel_parts().iter().filter_map(|part| part_hull(part, mesh)).collect();
    if parts.is_empty() {
        return Err(failure(format!(
            "none of the {} parts V-HACD found has a valid convex hull",
            decomposition.voxel_parts().len()
        )));
    }
    Ok(parts)
}

/// Rejects meshes that would make parry's voxelizer panic or divide by a zero size.
fn validate_for_decomposition(mesh: &TriMeshData) -> Result<(), String> {
    if let Some((i, v)) = mesh.vertices.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(format!("vertices[{i}] has a non-finite position {v}"));
    }
    let count = mesh.vertices.len();
    let out_of_range =
        mesh.indices.iter().enumerate().find(|(_, tri)| tri.iter().any(|&i| i as usize >= count));
    if let Some((t, tri)) = out_of_range {
        return Err(format!("indices[{t}] = {tri:?} is out of range: the mesh has {count} vertices"));
    }
    let (min, max) = mesh_aabb(mesh);
    let size = max - min;
    if !size.is_finite() || size.max_element() <= 0.0 {
        return Err(format!("the mesh's bounding box has an unusable size {size}"));
    }
    let vertex = |i: u32| mesh.vertices[i as usize];
    let has_area = mesh.indices.iter().any(|&[a, b, c]| {
        let (a, b, c) = (vertex(a), vertex(b), vertex(c));
        (b - a).cross(c - a).length_squared() > 0.0
    });
    if !has_area {
        return Err("every triangle has zero area".to_string());
    }
    Ok(())
}

/// The convex hull of one V-HACD part, or `None` when no non-degenerate hull exists.
fn part_hull(part: &VoxelSet, mesh: &TriMeshData) -> Option<SharedShape> {
    if part.voxels().is_empty() {
        return None;
    }
    // The clipped triangles share many corners; removing exact duplicates makes the hull cheaper.
    let mut seen = HashSet::new();
    let surface: Vec<Vector> = part
        .compute_primitive_intersections(&mesh.vertices, &mesh.indices)
        .into_iter()
        .filter(|p| seen.insert(p.to_array().map(f32::to_bits)))
        .collect();
    let from_surface = SharedShape::convex_hull(&surface).filter(has_volume);
    from_surface.or_else(|| SharedShape::convex_hull(&voxel_corners(part)).filter(has_volume))
}

/// Whether a hull encloses some volume: a flat "hull" would be useless as a collider.
fn has_volume(shape: &SharedShape) -> bool {
    let volume = shape.mass_properties(1.0).mass();
    volume.is_finite() && volume > 0.0
}

/// The corners of the part's surface voxels (their hull contains the whole part).
fn voxel_corners(part: &VoxelSet) -> Vec<Vector> {
    let half = part.scale / 2.0;
    let mut corners = Vec::new();
    for voxel in part.voxels().iter().filter(|v| v.is_on_surface) {
        let center = part.origin + voxel.coords.as_vec3() * part.scale;
        for corner in 0..8 {
            let sign = |bit: u32| if corner & (1 << bit) == 0 { -half } else { half };
            corners.push(center + Vector::new(sign(0), sign(1), sign(2)));
        }
    }
    corners
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source() -> PathBuf {
        PathBuf::from("test/object.obj")
    }

    fn parse(text: &str) -> Result<TriMeshData, MeshError> {
        parse_obj(text, &source())
    }

    /// The line and message of a parse error; fails the test for any other outcome.
    fn parse_failure(text: &str) -> (usize, String) {
        match parse(text) {
            Err(MeshError::Parse { path, line, message }) => {
                assert_eq!(path, source());
                (line, message)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    /// A 0.1 x 0.06 x 0.04 m box as OBJ text, with quads and a mix of reference forms.
    const BOX: &str = "\
# box
mtllib box.mtl
o box
v 0 0 0
v 0.1 0 0
v 0.1 0.06 0
v 0 0.06 0
v 0 0 0.04 1.0
v 0.1 0 0.04
v 0.1 0.06 0.04
v 0 0.06 0.04
vt 0 0
vt 1 0
vt 1 1
vn 0 0 -1
vn 0 0 1
g sides
usemtl material_0
s off
f 1/1/1 4/2/1 3/3/1 2/1/1
f 5//2 6//2 7//2 8//2
f 1/1 2/2 6/3 5/1
f -7 -6 -2 -3
f 3 4 8 7   # trailing comment
f -8/1/1 -4/2/1 -1/3/1 -5/1/1
l 1 2
";

    #[test]
    fn parses_quads_reference_forms_and_negative_indices() {
        let mesh = parse(BOX).unwrap();
        assert_eq!(mesh.vertices.len(), 8);
        assert_eq!(mesh.indices.len(), 12);
        assert_eq!(mesh.source, source());
        assert_eq!(mesh.vertices[6], Vector::new(0.1, 0.06, 0.04));
        // `f 1/1/1 4/2/1 3/3/1 2/1/1` fans around its first vertex.
        assert_eq!(mesh.indices[0..2], [[0, 3, 2], [0, 2, 1]]);
        // After 8 vertices, `f -7 -6 -2 -3` is `f 2 3 7 6`.
        assert_eq!(mesh.indices[6..8], [[1, 2, 6], [1, 6, 5]]);
        assert_eq!(mesh.indices[8..10], [[2, 3, 7], [2, 7, 6]]);
        assert_eq!(mesh.indices[10..12], [[0, 4, 7], [0, 7, 3]]);
        let (min, max) = mesh_aabb(&mesh);
        assert_eq!(min, Vector::ZERO);
        assert_eq!(max, Vector::new(0.1, 0.06, 0.04));
    }

    #[test]
    fn accepts_crlf_and_byte_order_mark() {
        let text = "\u{feff}v 0 0 0\r\nv 1 0 0\r\n\r\nv 0 1 0\r\nf 1 2 3\r\n";
        let mesh = parse(text).unwrap();
        assert_eq!(mesh.vertices.len(), 3);
        assert_eq!(mesh.indices, [[0, 1, 2]]);
    }

    #[test]
    fn bad_number_names_its_line() {
        let (line, message) = parse_failure("v 0 0 0\n# note\nv 1.0 abc 0\nf 1 2 3\n");
        assert_eq!(line, 3);
        assert!(message.contains("`abc`"), "{message}");
        let (line, _) = parse_failure("v 0 0 0\nv 0 1 0\nv 1 0 0\nf 1 2 x\n");
        assert_eq!(line, 4);
    }

    #[test]
    fn short_and_non_finite_vertices_are_rejected() {
        let (line, message) = parse_failure("v 0 0 0\nv 1 2\n");
        assert_eq!(line, 2);
        assert!(message.contains("2 coordinates"), "{message}");
        let (line, message) = parse_failure("\nv 0 nan 0\n");
        assert_eq!(line, 2);
        assert!(message.contains("not finite"), "{message}");
        let (line, _) = parse_failure("v 1e39 0 0\n");
        assert_eq!(line, 1);
    }

    #[test]
    fn out_of_range_indices_name_index_and_vertex_count() {
        let (line, message) = parse_failure("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 9\n");
        assert_eq!(line, 5);
        assert!(message.contains("index 9") && message.contains("3 vertices"), "{message}");
        let (line, message) = parse_failure("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n");
        assert_eq!(line, 4);
        assert!(message.contains("-4") && message.contains("3 vertices"), "{message}");
        // A face may only use vertices defined above it.
        let (line, _) = parse_failure("v 0 0 0\nv 1 0 0\nf 1 2 3\nv 0 1 0\n");
        assert_eq!(line, 3);
        let (line, message) = parse_failure("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
        assert_eq!(line, 4);
        assert!(message.contains("index 0"), "{message}");
    }

    #[test]
    fn face_with_two_vertices_is_rejected() {
        let (line, message) = parse_failure("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n");
        assert_eq!(line, 4);
        assert!(message.contains("2 vertices"), "{message}");
        let (line, _) = parse_failure("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 /2 3\n");
        assert_eq!(line, 4);
    }

    #[test]
    fn files_without_triangles_are_empty() {
        for text in [
            "",
            "# only\n# comments\n\n",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
            "vt 0 0\nvn 0 0 1\no nothing\n",
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 3 3 3\n",
        ] {
            match parse(text) {
                Err(MeshError::Empty { path }) => assert_eq!(path, source()),
                other => panic!("expected Empty for {text:?}, got {other:?}"),
            }
        }
    }

    #[test]
    fn degenerate_triangles_are_dropped_when_others_remain() {
        let mesh = parse("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\nf 1 2 3\nf 1 2 2 3\n").unwrap();
        // `f 1 2 2 3` fans into (1 2 2), dropped, and (1 2 3).
        assert_eq!(mesh.indices, [[0, 1, 2], [0, 1, 2]]);
    }

    #[test]
    fn errors_name_the_file() {
        let error = parse("v 0 0 0\nv 0 x 0\n").unwrap_err();
        assert_eq!(error.to_string(), "test/object.obj:2: vertex coordinate `x` is not a number");
        let error = parse("").unwrap_err();
        assert!(error.to_string().contains("test/object.obj"), "{error}");
        let missing = Path::new("/nonexistent/dir/textured_simple.obj");
        match load_obj(missing) {
            Err(error @ MeshError::Io { .. }) => {
                assert!(error.to_string().contains("/nonexistent/dir/textured_simple.obj"), "{error}");
            }
            other => panic!("expected an I/O error, got {other:?}"),
        }
    }

    #[test]
    fn load_obj_reads_a_file() {
        let path = std::env::temp_dir().join(format!("mesh_rs_test_{}.obj", std::process::id()));
        std::fs::write(&path, BOX).unwrap();
        let loaded = load_obj(&path);
        std::fs::remove_file(&path).unwrap();
        let mesh = loaded.unwrap();
        assert_eq!(mesh.indices.len(), 12);
        assert_eq!(mesh.source, path);
    }

    /// An L-shaped prism: the profile is a 0.2 m square minus a 0.15 m square, extruded 0.05 m.
    /// Caps are hexagons written from the reflex corner, so their fan triangulation is valid.
    const L_SHAPE: &str = "\
v 0 0 0
v 0.2 0 0
v 0.2 0.05 0
v 0.05 0.05 0
v 0.05 0.2 0
v 0 0.2 0
v 0 0 0.05
v 0.2 0 0.05
v 0.2 0.05 0.05
v 0.05 0.05 0.05
v 0.05 0.2 0.05
v 0 0.2 0.05
f 4 3 2 1 6 5
f 10 11 12 7 8 9
f 1 2 8 7
f 2 3 9 8
f 3 4 10 9
f 4 5 11 10
f 5 6 12 11
f 6 1 7 12
";
    const L_VOLUME: f32 = (0.2 * 0.05 + 0.05 * 0.15) * 0.05;

    fn total_volume(parts: &[SharedShape]) -> f32 {
        parts.iter().map(|part| part.mass_properties(1.0).mass()).sum()
    }

    fn union_aabb(parts: &[SharedShape]) -> (Vector, Vector) {
        let mut min = Vector::splat(f32::INFINITY);
        let mut max = Vector::splat(f32::NEG_INFINITY);
        for part in parts {
            let convex = part.as_convex_polyhedron().expect("parts are convex polyhedra");
            for &p in convex.points() {
                min = min.min(p);
                max = max.max(p);
            }
        }
        (min, max)
    }

    #[test]
    fn concave_l_shape_splits_into_parts_covering_it() {
        let mesh = parse(L_SHAPE).unwrap();
        assert_eq!(mesh.indices.len(), 2 * 4 + 6 * 2);
        let parts = convex_decomposition(&mesh).unwrap();
        assert!(parts.len() >= 2, "an L shape is concave, got {} part(s)", parts.len());

        let (mesh_min, mesh_max) = mesh_aabb(&mesh);
        let (min, max) = union_aabb(&parts);
        assert!((min - mesh_min).abs().max_element() < 0.005, "{min} vs {mesh_min}");
        assert!((max - mesh_max).abs().max_element() < 0.005, "{max} vs {mesh_max}");

        let volume = total_volume(&parts);
        assert!((volume - L_VOLUME).abs() < 0.25 * L_VOLUME, "parts {volume} m^3, L {L_VOLUME} m^3");
        // A single hull would fill the notch: 0.2 x 0.2 x 0.05 minus the cut-off corner triangle.
        let single_hull = (0.04 - 0.15 * 0.15 / 2.0) * 0.05;
        assert!(volume < single_hull * 0.95, "parts {volume} m^3 do not carve the notch");
    }

    #[test]
    fn convex_box_keeps_its_volume() {
        let mesh = parse(BOX).unwrap();
        let parts = convex_decomposition(&mesh).unwrap();
        assert!(!parts.is_empty());
        let box_volume = 0.1 * 0.06 * 0.04;
        let volume = total_volume(&parts);
        assert!((volume - box_volume).abs() < 0.1 * box_volume, "parts {volume} m^3, box {box_volume} m^3");
        let (min, max) = union_aabb(&parts);
        assert!(
            min.abs().max_element() < 0.005
                && (max - Vector::new(0.1, 0.06, 0.04)).abs().max_element() < 0.005
        );
    }

    #[test]
    fn decomposition_rejects_bad_meshes_without_panicking() {
        let mut mesh = parse(BOX).unwrap();
        mesh.indices.push([0, 1, 42]);
        match convex_decomposition(&mesh) {
            Err(MeshError::Decomposition { path, message }) => {
                assert_eq!(path, source());
                assert!(message.contains("42"), "{message}");
            }
            other => panic!("expected a decomposition error, got {other:?}"),
        }

        let mut mesh = parse(BOX).unwrap();
        mesh.vertices[2].y = f32::NAN;
        assert!(matches!(convex_decomposition(&mesh), Err(MeshError::Decomposition { .. })));

        // Three distinct vertices on one line, and one point repeated: no triangle has area.
        for text in ["v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n"] {
            let mesh = parse(text).unwrap();
            assert!(matches!(convex_decomposition(&mesh), Err(MeshError::Decomposition { .. })), "{text:?}");
        }

        let empty = TriMeshData { vertices: Vec::new(), indices: Vec::new(), source: source() };
        assert!(matches!(convex_decomposition(&empty), Err(MeshError::Empty { .. })));
    }

    #[test]
    fn flat_and_open_meshes_do_not_panic() {
        // A single triangle and an open square sheet: flat, so any part found is at most a voxel slab.
        for text in [
            "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n",
            "v 0 0 0\nv 0.1 0 0\nv 0.1 0.1 0\nv 0 0.1 0\nf 1 2 3 4\n",
        ] {
            let mesh = parse(text).unwrap();
            if let Ok(parts) = convex_decomposition(&mesh) {
                assert!(total_volume(&parts) < 0.1 * 0.1 * 0.01, "{text:?}");
            }
        }
    }
}
