//! Triangle meshes shared by the robot loader (URDF visuals, STL/OBJ files) and the renderer.

/// An indexed triangle mesh in its own frame (metres), with per-vertex normals.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<[f32; 3]>,
    /// Triangle vertex indices, three per triangle, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}
