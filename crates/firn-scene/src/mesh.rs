//! Closed triangle meshes (OBJ, read with tobj) as body shapes: inside test and volume.

use firn_math::{Real, Vector3};
use std::io::{BufReader, Read};
use std::path::Path;

/// Largest mesh file read (bytes): far above any mesh a scene samples, far below what would
/// exhaust memory.
pub const MAX_MESH_BYTES: u64 = 1 << 30;

/// A closed, consistently oriented or not, triangle mesh with a 2D bucket grid over (y, z) for
/// fast inside tests by ray parity along +x.
#[derive(Clone, Debug, PartialEq)]
pub struct TriangleMesh {
    tris: Vec<[Vector3; 3]>,
    min: Vector3,
    max: Vector3,
    cells: usize,
    buckets: Vec<Vec<u32>>,
}

impl TriangleMesh {
    /// Load every object of an OBJ file (triangulated), scaled by `scale` and moved by
    /// `offset` (m). The file must be a regular file (links are followed) of at most
    /// [`MAX_MESH_BYTES`]; its material libraries are not read.
    pub fn load(path: &Path, scale: Real, offset: Vector3) -> Result<Self, String> {
        let meta = std::fs::metadata(path).map_err(|e| e.to_string())?;
        if !meta.is_file() {
            return Err("not a regular file".into());
        }
        if meta.len() > MAX_MESH_BYTES {
            return Err(format!(
                "{} bytes exceeds the limit of {MAX_MESH_BYTES} bytes",
                meta.len()
            ));
        }
        let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
        let models = read_obj(file, MAX_MESH_BYTES)?;
        let mut tris = Vec::new();
        for m in &models {
            let p = &m.mesh.positions;
            let v = |i: u32| {
                let i = i as usize * 3;
                Vector3::new(p[i], p[i + 1], p[i + 2]) * scale + offset
            };
            for t in m.mesh.indices.chunks_exact(3) {
                tris.push([v(t[0]), v(t[1]), v(t[2])]);
            }
        }
        if tris.is_empty() {
            return Err("the file holds no triangles".into());
        }
        Ok(Self::from_triangles(tris))
    }

    /// A mesh from triangles (m).
    pub fn from_triangles(tris: Vec<[Vector3; 3]>) -> Self {
        let mut min = Vector3::repeat(Real::MAX);
        let mut max = Vector3::repeat(Real::MIN);
        for t in &tris {
            for v in t {
                min = min.inf(v);
                max = max.sup(v);
            }
        }
        let cells = ((tris.len() as f64).sqrt().ceil() as usize).clamp(1, 256);
        let mut buckets = vec![Vec::new(); cells * cells];
        let ext = (max - min).map(|e| e.max(1e-12));
        let cell = |y: Real, z: Real| {
            let cy =
                (((y - min.y) / ext.y) * cells as Real).clamp(0.0, cells as Real - 1.0) as usize;
            let cz =
                (((z - min.z) / ext.z) * cells as Real).clamp(0.0, cells as Real - 1.0) as usize;
            (cy, cz)
        };
        for (i, t) in tris.iter().enumerate() {
            let lo = t[0].inf(&t[1]).inf(&t[2]);
            let hi = t[0].sup(&t[1]).sup(&t[2]);
            let (y0, z0) = cell(lo.y, lo.z);
            let (y1, z1) = cell(hi.y, hi.z);
            for cy in y0..=y1 {
                for cz in z0..=z1 {
                    buckets[cy * cells + cz].push(i as u32);
                }
            }
        }
        TriangleMesh {
            tris,
            min,
            max,
            cells,
            buckets,
        }
    }

    /// Bounding box (m).
    pub fn bounds(&self) -> (Vector3, Vector3) {
        (self.min, self.max)
    }

    /// Enclosed volume (m^3) by the divergence theorem (absolute value: orientation-free).
    pub fn volume(&self) -> Real {
        let v: f64 = self
            .tris
            .iter()
            .map(|t| {
                t[0].cast::<f64>()
                    .dot(&t[1].cast::<f64>().cross(&t[2].cast::<f64>()))
                    / 6.0
            })
            .sum();
        v.abs() as Real
    }

    /// Whether `p` is inside: parity of the crossings of the ray from `p` along +x. The query
    /// is nudged off the lattice by a tiny fixed amount so rays do not graze shared edges.
    pub fn contains(&self, p: &Vector3) -> bool {
        if (0..3).any(|a| p[a] < self.min[a] || p[a] > self.max[a]) {
            return false;
        }
        let ext = self.max - self.min;
        let (y, z) = (p.y + 1.234_567e-6 * ext.y, p.z + 2.345_678e-6 * ext.z);
        let cy = (((y - self.min.y) / ext.y.max(1e-12)) * self.cells as Real)
            .clamp(0.0, self.cells as Real - 1.0) as usize;
        let cz = (((z - self.min.z) / ext.z.max(1e-12)) * self.cells as Real)
            .clamp(0.0, self.cells as Real - 1.0) as usize;
        let mut inside = false;
        for &i in &self.buckets[cy * self.cells + cz] {
            let [a, b, c] = self.tris[i as usize];
            // Barycentric coordinates of (y, z) in the triangle projected on the y-z plane.
            let d = (b.y - a.y) * (c.z - a.z) - (c.y - a.y) * (b.z - a.z);
            if d.abs() < 1e-20 {
                continue;
            }
            let u = ((y - a.y) * (c.z - a.z) - (c.y - a.y) * (z - a.z)) / d;
            let v = ((b.y - a.y) * (z - a.z) - (y - a.y) * (b.z - a.z)) / d;
            if u < 0.0 || v < 0.0 || u + v > 1.0 {
                continue;
            }
            let x = a.x + u * (b.x - a.x) + v * (c.x - a.x);
            if x > p.x {
                inside = !inside;
            }
        }
        inside
    }
}

/// The models of an OBJ stream, refused once it holds more than `limit` bytes (a file that
/// grows while it is read).
fn read_obj(r: impl Read, limit: u64) -> Result<Vec<tobj::Model>, String> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let mut bounded = r.take(limit.saturating_add(1));
    let loaded = tobj::load_obj_buf(&mut BufReader::new(&mut bounded), &opts, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    });
    if bounded.limit() == 0 {
        return Err(format!(
            "more than {limit} bytes: exceeds the limit of {limit} bytes"
        ));
    }
    loaded.map(|(models, _)| models).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_endless_streams_are_refused() {
        let e = TriangleMesh::load(Path::new("/dev/zero"), 1.0, Vector3::zeros()).unwrap_err();
        assert_eq!(e, "not a regular file");
        let e = read_obj(std::io::repeat(b'v'), 1000).unwrap_err();
        assert!(e.contains("exceeds the limit of 1000 bytes"), "{e}");
        let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let models = read_obj(tri.as_bytes(), tri.len() as u64).unwrap();
        assert_eq!(models[0].mesh.indices, [0, 1, 2]);
    }

    /// An axis-aligned box as 12 triangles.
    fn cube(lo: Vector3, hi: Vector3) -> TriangleMesh {
        let v = |i: usize| {
            Vector3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        };
        let quads = [
            [0, 1, 3, 2],
            [4, 6, 7, 5],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 2, 6, 4],
            [1, 5, 7, 3],
        ];
        let mut tris = Vec::new();
        for q in quads {
            tris.push([v(q[0]), v(q[1]), v(q[2])]);
            tris.push([v(q[0]), v(q[2]), v(q[3])]);
        }
        TriangleMesh::from_triangles(tris)
    }

    #[test]
    fn a_cube_mesh_has_its_volume_and_inside() {
        let m = cube(Vector3::new(0.1, 0.2, 0.3), Vector3::new(0.5, 0.4, 0.7));
        assert!((m.volume() - 0.4 * 0.2 * 0.4).abs() < 1e-6);
        assert!(m.contains(&Vector3::new(0.3, 0.3, 0.5)));
        assert!(!m.contains(&Vector3::new(0.6, 0.3, 0.5)));
        assert!(!m.contains(&Vector3::new(0.05, 0.3, 0.5)));
        // Points on the lattice through shared edges and vertices are classified consistently.
        let mut n = 0;
        for i in 0..41 {
            for j in 0..21 {
                let p = Vector3::new(0.1 + i as Real * 0.01, 0.2 + j as Real * 0.01, 0.5);
                n += usize::from(m.contains(&p));
            }
        }
        assert!((39 * 19..=41 * 21).contains(&n), "{n}");
    }
}
