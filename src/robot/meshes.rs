//! Mesh files for URDF visuals and collisions: STL (binary or ASCII), Wavefront OBJ (with
//! its `.mtl` materials) and Collada `.dae` (through `mesh-loader`, with its materials)
//! loaded into [`TriMesh`] parts, one per material colour, and URDF mesh file names
//! (`package://`, `file://`, relative, absolute) resolved to paths.

use super::RobotError;
use crate::mesh::TriMesh;
use std::path::{Path, PathBuf};

/// Resolve a URDF mesh `filename` to an existing file.
///
/// - `package://NAME/rest`: look for a folder `NAME` in `base_dir` and each of its parents
///   (also `base_dir` itself when its own name is `NAME`), then in each of `package_roots`
///   (as `root/NAME/rest`, or `root/rest` when the root itself is the package folder).
/// - `file:///abs/path`: that path.
/// - a relative path: relative to `base_dir` (the URDF's directory).
///
/// The error names the file name and every place searched.
pub fn resolve_mesh_path(
    filename: &str,
    base_dir: &Path,
    package_roots: &[PathBuf],
) -> Result<PathBuf, RobotError> {
    let mut tried = Vec::new();
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, sub) = rest.split_once('/').unwrap_or((rest, ""));
        let mut candidates = Vec::new();
        for dir in base_dir.ancestors() {
            if dir.file_name().is_some_and(|n| n == pkg) {
                candidates.push(dir.join(sub));
            }
            candidates.push(dir.join(pkg).join(sub));
        }
        for root in package_roots {
            candidates.push(root.join(pkg).join(sub));
            if root.file_name().is_some_and(|n| n == pkg) {
                candidates.push(root.join(sub));
            }
        }
        for c in candidates {
            if c.is_file() {
                return Ok(c);
            }
            tried.push(c);
        }
    } else {
        let p = match filename.strip_prefix("file://") {
            Some(abs) => PathBuf::from(abs),
            None => {
                let p = Path::new(filename);
                if p.is_absolute() {
                    p.to_path_buf()
                } else {
                    base_dir.join(p)
                }
            }
        };
        if p.is_file() {
            return Ok(p);
        }
        tried.push(p);
    }
    Err(RobotError::MeshNotFound {
        filename: filename.to_string(),
        tried: tried
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// One part of a mesh file: the triangles drawn in one material colour.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshPart {
    /// The triangles, in the file's frame and units.
    pub mesh: TriMesh,
    /// The material's diffuse RGBA colour, when the file gives one.
    pub color: Option<[f32; 4]>,
}

/// The lower-case extension of `path`.
fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

/// Load an STL, OBJ or Collada file (by extension, case-insensitive) as parts, one per
/// material colour (STL: one uncoloured part). Fails on a file without triangles.
pub fn load_mesh_parts(path: &Path) -> Result<Vec<MeshPart>, RobotError> {
    let ext = extension(path);
    let parts = match ext.as_str() {
        "stl" => vec![MeshPart {
            mesh: load_stl(path)?,
            color: None,
        }],
        "obj" => load_obj_parts(path)?,
        "dae" => load_collada_parts(path)?,
        _ => {
            return Err(RobotError::Mesh {
                path: path.display().to_string(),
                message: format!(
                    "unsupported mesh format '{ext}' (STL, OBJ and Collada .dae are supported)"
                ),
            })
        }
    };
    let parts = merge_same_colour(parts);
    if parts.iter().all(|p| p.mesh.indices.is_empty()) {
        return Err(RobotError::Mesh {
            path: path.display().to_string(),
            message: "mesh has no triangles".into(),
        });
    }
    Ok(parts)
}

/// Load a mesh file (see [`load_mesh_parts`]) as one mesh with `scale` applied per axis
/// (normals follow the inverse-transpose of the scale). A mirror scale (odd number of
/// negative factors) keeps triangles counter-clockwise from outside.
pub fn load_mesh(path: &Path, scale: [f64; 3]) -> Result<TriMesh, RobotError> {
    let mut mesh = TriMesh::default();
    for p in load_mesh_parts(path)? {
        super::primitives::append(&mut mesh, &p.mesh);
    }
    Ok(scale_mesh(mesh, scale))
}

/// Parts with the same colour joined into one (fewer draws); empty parts dropped; the
/// order of first appearance kept.
fn merge_same_colour(parts: Vec<MeshPart>) -> Vec<MeshPart> {
    let mut out: Vec<MeshPart> = Vec::new();
    for p in parts.into_iter().filter(|p| !p.mesh.indices.is_empty()) {
        match out.iter_mut().find(|o| o.color == p.color) {
            Some(o) => super::primitives::append(&mut o.mesh, &p.mesh),
            None => out.push(p),
        }
    }
    out
}

/// Load a Collada file with `mesh-loader`: one part per geometry, coloured by its
/// material's diffuse colour (the document's unit and node transforms applied).
pub fn load_collada_parts(path: &Path) -> Result<Vec<MeshPart>, RobotError> {
    let err = |message: String| RobotError::Mesh {
        path: path.display().to_string(),
        message,
    };
    let scene = mesh_loader::Loader::default()
        .load_collada(path)
        .map_err(|e| err(format!("invalid Collada: {e}")))?;
    let mut parts = Vec::with_capacity(scene.meshes.len());
    for (i, m) in scene.meshes.iter().enumerate() {
        let nv = m.vertices.len();
        if m.faces.iter().flatten().any(|&k| k as usize >= nv) {
            return Err(err(format!("geometry '{}': index out of range", m.name)));
        }
        let mut mesh = TriMesh::default();
        for f in &m.faces {
            let v = |k: u32| m.vertices[k as usize];
            mesh.push_flat_triangle(v(f[0]), v(f[1]), v(f[2]));
        }
        let color = scene
            .materials
            .get(i)
            .and_then(|mat| mat.color.diffuse)
            .filter(|c| c.iter().all(|x| x.is_finite()));
        parts.push(MeshPart { mesh, color });
    }
    Ok(parts)
}

/// Scale a mesh per axis, fixing normals and winding.
pub fn scale_mesh(mut mesh: TriMesh, scale: [f64; 3]) -> TriMesh {
    if scale == [1.0, 1.0, 1.0] {
        return mesh;
    }
    let s = scale.map(|x| x as f32);
    for p in &mut mesh.positions {
        for k in 0..3 {
            p[k] *= s[k];
        }
    }
    for n in &mut mesh.normals {
        let mut m = [0.0f32; 3];
        for k in 0..3 {
            m[k] = if s[k] != 0.0 { n[k] / s[k] } else { 0.0 };
        }
        let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        *n = if l > 0.0 {
            [m[0] / l, m[1] / l, m[2] / l]
        } else {
            [0.0, 0.0, 1.0]
        };
    }
    if s[0] * s[1] * s[2] < 0.0 {
        for t in mesh.indices.chunks_mut(3) {
            t.swap(1, 2);
        }
    }
    mesh
}

/// Flat-shaded mesh from a triangle soup: three vertices per triangle, each with the face
/// normal (degenerate triangles are dropped).
fn flat_mesh(tris: impl Iterator<Item = [[f32; 3]; 3]>) -> TriMesh {
    let mut m = TriMesh::default();
    for [a, b, c] in tris {
        m.push_flat_triangle(a, b, c);
    }
    m
}

/// Load a binary or ASCII STL file (flat normals from the vertex order).
pub fn load_stl(path: &Path) -> Result<TriMesh, RobotError> {
    let err = |message: String| RobotError::Mesh {
        path: path.display().to_string(),
        message,
    };
    let mut file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let stl = stl_io::read_stl(&mut file).map_err(|e| err(format!("invalid STL: {e}")))?;
    let nv = stl.vertices.len();
    for f in &stl.faces {
        if f.vertices.iter().any(|&i| i >= nv) {
            return Err(err("face index out of range".into()));
        }
    }
    let v = |i: usize| {
        let p = stl.vertices[i];
        [p[0], p[1], p[2]]
    };
    Ok(flat_mesh(stl.faces.iter().map(|f| {
        [v(f.vertices[0]), v(f.vertices[1]), v(f.vertices[2])]
    })))
}

/// Load a Wavefront OBJ file: one part per object, coloured by its `.mtl` material's
/// diffuse colour (`Kd`, alpha from `d`); polygons triangulated; file normals when present,
/// flat face normals otherwise. A material library that cannot be read leaves the parts
/// uncoloured, with a warning naming the file.
pub fn load_obj_parts(path: &Path) -> Result<Vec<MeshPart>, RobotError> {
    let err = |message: String| RobotError::Mesh {
        path: path.display().to_string(),
        message,
    };
    let opts = tobj::LoadOptions {
        single_index: true,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) =
        tobj::load_obj(path, &opts).map_err(|e| err(format!("invalid OBJ: {e}")))?;
    let materials = materials.unwrap_or_else(|e| {
        tracing::warn!(
            "mesh '{}': materials not loaded ({e}); drawn in the URDF colour",
            path.display()
        );
        Vec::new()
    });
    let mut parts = Vec::with_capacity(models.len());
    for model in models {
        let color = model
            .mesh
            .material_id
            .and_then(|i| materials.get(i))
            .and_then(|m| {
                let [r, g, b] = m.diffuse?;
                Some([r, g, b, m.dissolve.unwrap_or(1.0)])
            })
            .filter(|c| c.iter().all(|x| x.is_finite()));
        let mesh = obj_model_mesh(&model).map_err(err)?;
        parts.push(MeshPart { mesh, color });
    }
    Ok(parts)
}

/// The triangles of one OBJ model.
fn obj_model_mesh(model: &tobj::Model) -> Result<TriMesh, String> {
    let mesh = &model.mesh;
    let nv = mesh.positions.len() / 3;
    if mesh.indices.iter().any(|&i| i as usize >= nv) {
        return Err(format!("object '{}': index out of range", model.name));
    }
    let pos = |i: u32| {
        let i = i as usize * 3;
        [
            mesh.positions[i],
            mesh.positions[i + 1],
            mesh.positions[i + 2],
        ]
    };
    if mesh.normals.len() != mesh.positions.len() {
        return Ok(flat_mesh(
            mesh.indices
                .chunks_exact(3)
                .map(|t| [pos(t[0]), pos(t[1]), pos(t[2])]),
        ));
    }
    let mut part = TriMesh {
        positions: (0..nv as u32).map(pos).collect(),
        normals: Vec::with_capacity(nv),
        indices: mesh.indices.clone(),
    };
    for n in mesh.normals.chunks_exact(3) {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        part.normals.push(if l > 0.0 && l.is_finite() {
            [n[0] / l, n[1] / l, n[2] / l]
        } else {
            [0.0, 0.0, 1.0]
        });
    }
    Ok(part)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmpdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hs_meshes_{name}_{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn ascii_stl_and_obj_load_with_scale() {
        let d = tmpdir("load");
        let stl = d.join("tri.stl");
        std::fs::write(
            &stl,
            "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n",
        )
        .unwrap();
        let m = load_mesh(&stl, [2.0, 3.0, 1.0]).unwrap();
        assert_eq!(m.indices.len(), 3);
        assert_eq!(m.positions[1], [2.0, 0.0, 0.0]);
        assert_eq!(m.positions[2], [0.0, 3.0, 0.0]);
        assert!((m.normals[0][2] - 1.0).abs() < 1e-6);

        let obj = d.join("quad.OBJ");
        std::fs::write(&obj, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
        let m = load_mesh(&obj, [1.0, 1.0, -1.0]).unwrap();
        assert_eq!(m.indices.len(), 6, "quad triangulated");
        // Mirrored in z: normals flip to −z, winding swapped so they stay consistent.
        assert!((m.normals[0][2] + 1.0).abs() < 1e-6);
    }

    #[test]
    fn package_and_relative_resolution() {
        let d = tmpdir("resolve");
        let pkg = d.join("my_pkg").join("meshes");
        std::fs::create_dir_all(&pkg).unwrap();
        std::fs::write(pkg.join("a.stl"), "solid\nendsolid\n").unwrap();
        let urdf_dir = d.join("my_pkg").join("urdf");
        std::fs::create_dir_all(&urdf_dir).unwrap();
        // Found from the URDF's directory by walking up to the package folder.
        let p = resolve_mesh_path("package://my_pkg/meshes/a.stl", &urdf_dir, &[]).unwrap();
        assert!(p.ends_with("my_pkg/meshes/a.stl"));
        // Relative to the URDF directory.
        let p = resolve_mesh_path("../meshes/a.stl", &urdf_dir, &[]).unwrap();
        assert!(p.is_file());
        // Via an explicit package root from elsewhere.
        let p = resolve_mesh_path(
            "package://my_pkg/meshes/a.stl",
            Path::new("/"),
            std::slice::from_ref(&d),
        )
        .unwrap();
        assert!(p.is_file());
        // Missing: error names the file and where it looked.
        let e = resolve_mesh_path("package://other/x.stl", &urdf_dir, &[]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("package://other/x.stl") && msg.contains("other"),
            "{msg}"
        );
        let e = load_mesh(&d.join("x.ply"), [1.0; 3])
            .unwrap_err()
            .to_string();
        assert!(e.contains("x.ply"), "{e}");
    }
}
