//! Triangle meshes of URDF primitives (box, cylinder, sphere, capsule), flat or smooth
//! normals, counter-clockwise seen from outside, in the primitive's own frame (URDF
//! conventions: centred at the origin, cylinder and capsule along z).

use crate::mesh::TriMesh;

/// An axis-aligned box of full side lengths `size`, centred at the origin (flat normals).
pub fn box_mesh(size: [f64; 3]) -> TriMesh {
    let h = [
        (size[0] * 0.5) as f32,
        (size[1] * 0.5) as f32,
        (size[2] * 0.5) as f32,
    ];
    let mut m = TriMesh::default();
    // For each axis and sign, the face quad in counter-clockwise order seen from outside.
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for sign in [1.0f32, -1.0] {
            let corner = |su: f32, sv: f32| {
                let mut p = [0.0f32; 3];
                p[axis] = sign * h[axis];
                p[u] = su * h[u];
                p[v] = sv * h[v];
                p
            };
            let (a, b, c, d) = (
                corner(-1.0, -1.0),
                corner(1.0, -1.0),
                corner(1.0, 1.0),
                corner(-1.0, 1.0),
            );
            if sign > 0.0 {
                m.push_flat_triangle(a, b, c);
                m.push_flat_triangle(a, c, d);
            } else {
                m.push_flat_triangle(a, c, b);
                m.push_flat_triangle(a, d, c);
            }
        }
    }
    m
}

/// A cylinder of `radius` and `length` along z, centred at the origin, with `segments`
/// sides (at least 3): smooth side normals, flat caps.
pub fn cylinder_mesh(radius: f64, length: f64, segments: usize) -> TriMesh {
    let n = segments.max(3);
    let r = radius as f32;
    let hz = (length * 0.5) as f32;
    let mut m = TriMesh::default();
    let ring = |i: usize| {
        let a = std::f32::consts::TAU * (i % n) as f32 / n as f32;
        (a.cos(), a.sin())
    };
    // Side: two vertices per ring position, smooth normals.
    let side0 = m.positions.len() as u32;
    for i in 0..n {
        let (c, s) = ring(i);
        m.positions.push([r * c, r * s, -hz]);
        m.normals.push([c, s, 0.0]);
        m.positions.push([r * c, r * s, hz]);
        m.normals.push([c, s, 0.0]);
    }
    for i in 0..n as u32 {
        let j = (i + 1) % n as u32;
        let (b0, t0, b1, t1) = (
            side0 + 2 * i,
            side0 + 2 * i + 1,
            side0 + 2 * j,
            side0 + 2 * j + 1,
        );
        m.indices.extend_from_slice(&[b0, b1, t1, b0, t1, t0]);
    }
    // Caps.
    for (z, nz) in [(hz, 1.0f32), (-hz, -1.0)] {
        let centre = m.positions.len() as u32;
        m.positions.push([0.0, 0.0, z]);
        m.normals.push([0.0, 0.0, nz]);
        for i in 0..n {
            let (c, s) = ring(i);
            m.positions.push([r * c, r * s, z]);
            m.normals.push([0.0, 0.0, nz]);
        }
        for i in 0..n as u32 {
            let a = centre + 1 + i;
            let b = centre + 1 + (i + 1) % n as u32;
            if nz > 0.0 {
                m.indices.extend_from_slice(&[centre, a, b]);
            } else {
                m.indices.extend_from_slice(&[centre, b, a]);
            }
        }
    }
    m
}

/// A UV sphere of `radius` centred at the origin (`rings` ≥ 2 latitude bands,
/// `segments` ≥ 3 longitude bands), smooth normals.
pub fn sphere_mesh(radius: f64, rings: usize, segments: usize) -> TriMesh {
    capsule_mesh(radius, 0.0, rings, segments)
}

/// A capsule: a cylinder of `radius` and `length` along z capped by two hemispheres
/// (`length` = 0 gives a sphere). Smooth normals.
pub fn capsule_mesh(radius: f64, length: f64, rings: usize, segments: usize) -> TriMesh {
    let rings = rings.max(2) + (rings.max(2) % 2); // even, so the equator is a ring
    let segs = segments.max(3);
    let r = radius as f32;
    let hz = (length * 0.5) as f32;
    let half = rings / 2;
    // Rows of latitude; with a cylinder part the equator row is doubled (top and bottom).
    let extra = usize::from(length > 0.0);
    let nrows = rings + 1 + extra;
    let mut m = TriMesh::default();
    for k in 0..nrows {
        let i = if k <= half { k } else { k - extra };
        let offset = if k <= half { hz } else { -hz };
        let phi = std::f32::consts::PI * i as f32 / rings as f32; // 0 at +z
        let (sp, cp) = phi.sin_cos();
        for j in 0..=segs {
            let th = std::f32::consts::TAU * j as f32 / segs as f32;
            let (st, ct) = th.sin_cos();
            let nrm = [sp * ct, sp * st, cp];
            m.positions
                .push([r * nrm[0], r * nrm[1], r * nrm[2] + offset]);
            m.normals.push(nrm);
        }
    }
    let row = (segs + 1) as u32;
    let last = nrows as u32 - 2;
    for k in 0..nrows as u32 - 1 {
        for j in 0..segs as u32 {
            let a = k * row + j;
            let b = a + row;
            let (a1, b1) = (a + 1, b + 1);
            if k != 0 {
                m.indices.extend_from_slice(&[a, b, a1]);
            }
            if k != last {
                m.indices.extend_from_slice(&[a1, b, b1]);
            }
        }
    }
    m
}

/// Append mesh `b` to mesh `a`.
pub(crate) fn append(a: &mut TriMesh, b: &TriMesh) {
    let base = a.positions.len() as u32;
    a.positions.extend_from_slice(&b.positions);
    a.normals.extend_from_slice(&b.normals);
    a.indices.extend(b.indices.iter().map(|i| i + base));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume by the divergence theorem: positive iff triangles face outwards.
    fn volume(m: &TriMesh) -> f64 {
        m.indices
            .chunks(3)
            .map(|t| {
                let p = |i: u32| m.positions[i as usize].map(|x| x as f64);
                let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
                (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0]))
                    / 6.0
            })
            .sum()
    }

    fn check_valid(m: &TriMesh) {
        assert_eq!(m.positions.len(), m.normals.len());
        assert_eq!(m.indices.len() % 3, 0);
        assert!(m.indices.iter().all(|&i| (i as usize) < m.positions.len()));
        for n in &m.normals {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn box_volume_and_orientation() {
        let m = box_mesh([0.2, 0.3, 0.5]);
        check_valid(&m);
        assert_eq!(m.indices.len(), 36);
        assert!((volume(&m) - 0.03).abs() < 1e-7, "{}", volume(&m));
    }

    #[test]
    fn cylinder_volume_and_orientation() {
        let m = cylinder_mesh(0.1, 0.4, 64);
        check_valid(&m);
        let exact = std::f64::consts::PI * 0.01 * 0.4;
        let v = volume(&m);
        assert!(
            v > 0.0 && (v - exact).abs() / exact < 0.01,
            "{v} vs {exact}"
        );
    }

    #[test]
    fn sphere_and_capsule_volume() {
        let s = sphere_mesh(0.2, 32, 64);
        check_valid(&s);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.008;
        let v = volume(&s);
        assert!(
            v > 0.0 && (v - exact).abs() / exact < 0.01,
            "{v} vs {exact}"
        );
        let c = capsule_mesh(0.1, 0.3, 32, 64);
        check_valid(&c);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.001 + std::f64::consts::PI * 0.01 * 0.3;
        let v = volume(&c);
        assert!((v - exact).abs() / exact < 0.01, "{v} vs {exact}");
    }
}
