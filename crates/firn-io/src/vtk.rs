//! VTK XML output for ParaView and other engineering tools: one unstructured grid
//! (`.vtu`) per frame whose points are the particles, and a `.pvd` collection that lists the
//! frames with their times.
//!
//! Why `.vtu` and not `.vtp`: both hold points with point data equally well, but `.vtu` is what
//! meshio (and with it most Python tooling) reads, and a later per-rank `.pvtu` needs no other
//! format. Every particle is one `VTK_VERTEX` cell, so ParaView draws the points with any
//! representation (Surface, Points, Point Gaussian) and glyph filters find them.
//!
//! The grid is built with `vtkio` and written in its inline binary encoding: every data array
//! base64-encoded, little-endian, `UInt64` block headers, uncompressed. The `.pvd` collection
//! is not a data set (vtkio does not model it); it is a few lines of fixed XML whose only
//! variable parts are numbers and file names of our own making (`[A-Za-z0-9_.-]`), checked here.

use std::fmt::Write as _;
use std::path::Path;

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, IOBuffer, UnstructuredGridPiece,
    Version, VertexNumbers, Vtk,
};

use crate::atomic::write_atomic;
use crate::error::{IoError, Result};

/// The values of one point-data array, one tuple per point.
#[derive(Debug, Clone, Copy)]
pub enum VtkValues<'a> {
    /// `components` `f32`s per point (3: a vector, 9: a 3x3 tensor, row by row).
    Float {
        /// Components per point: 1, 3 or 9.
        components: u32,
        /// `components * points` values, point by point.
        values: &'a [f32],
    },
    /// One `u32` per point (ids, body indices).
    UInt(&'a [u32]),
    /// One `u8` per point (material indices).
    UChar(&'a [u8]),
}

/// A named point-data array of a [`VtkPoints`] file.
#[derive(Debug, Clone, Copy)]
pub struct VtkArray<'a> {
    /// Array name as ParaView shows it; non-empty ASCII without whitespace, unique.
    pub name: &'a str,
    /// The values.
    pub values: VtkValues<'a>,
}

/// Points (metres) with point data, written as an unstructured grid of vertex cells.
#[derive(Debug, Clone, Copy)]
pub struct VtkPoints<'a> {
    /// Point positions (metres); 2D data has z = 0.
    pub positions: &'a [[f32; 3]],
    /// Point-data arrays, in file order.
    pub arrays: &'a [VtkArray<'a>],
}

/// Whether `name` is usable as an array name or a file name inside a collection.
fn plain(name: &str, extra: &[u8]) -> bool {
    !name.is_empty()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || extra.contains(&b))
}

/// Encodes points as a VTK XML unstructured grid (`.vtu`) image.
///
/// Returns an error message if an array's length does not match the point count, a float
/// array has other than 1, 3 or 9 components, or a name is empty, not plain ASCII
/// (`[A-Za-z0-9_]`) or repeated.
pub fn encode_vtu(p: &VtkPoints) -> std::result::Result<Vec<u8>, String> {
    let n = p.positions.len();
    let mut point = Vec::with_capacity(p.arrays.len());
    for (k, a) in p.arrays.iter().enumerate() {
        if !plain(a.name, &[]) {
            return Err(format!(
                "array name {:?} must be non-empty ASCII letters, digits or '_'",
                a.name
            ));
        }
        if p.arrays[..k].iter().any(|b| b.name == a.name) {
            return Err(format!("two arrays are named '{}'", a.name));
        }
        let (len, per) = match a.values {
            VtkValues::Float { components, values } => (values.len(), components as usize),
            VtkValues::UInt(v) => (v.len(), 1),
            VtkValues::UChar(v) => (v.len(), 1),
        };
        if len != n * per {
            return Err(format!(
                "array '{}' has {len} values, {per} per point for {n} points needs {}",
                a.name,
                n * per
            ));
        }
        point.push(match a.values {
            VtkValues::Float { components, values } => {
                let attr = match components {
                    1 => Attribute::scalars(a.name, 1),
                    3 => Attribute::vectors(a.name),
                    9 => Attribute::tensors(a.name),
                    c => return Err(format!("array '{}' has {c} components", a.name)),
                };
                attr.with_data(IOBuffer::F32(values.to_vec()))
            }
            VtkValues::UInt(v) => {
                Attribute::scalars(a.name, 1).with_data(IOBuffer::U32(v.to_vec()))
            }
            VtkValues::UChar(v) => {
                Attribute::scalars(a.name, 1).with_data(IOBuffer::U8(v.to_vec()))
            }
        });
    }
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F32(p.positions.iter().flatten().copied().collect()),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n as u64).collect(),
                offsets: (1..=n as u64).collect(),
            },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes {
            point,
            cell: Vec::new(),
        },
    };
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    let mut bytes = Vec::new();
    vtk.write_xml(&mut bytes).map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// Writes points to `path` as a `.vtu` file, atomically (see [`write_atomic`]).
pub fn write_vtu(path: &Path, p: &VtkPoints) -> Result<()> {
    let bytes = encode_vtu(p).map_err(|reason| IoError::InvalidData {
        path: path.to_path_buf(),
        reason,
    })?;
    write_atomic(path, &bytes)
}

/// One data set of a `.pvd` collection: a file (relative to the collection) at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvdEntry<'a> {
    /// Simulated time (s).
    pub time: f64,
    /// File name relative to the collection's directory, `[A-Za-z0-9_.-]` only.
    pub file: &'a str,
    /// Piece of the data set at this time (0 for a whole frame; a distributed run's per-rank
    /// pieces are parts `0..ranks` of one time, which ParaView shows as one multiblock).
    pub part: u32,
}

/// Encodes a ParaView collection (`.pvd`) of `entries`; errors name a bad file name or time.
pub fn encode_pvd(entries: &[PvdEntry]) -> std::result::Result<Vec<u8>, String> {
    let mut s = String::with_capacity(96 + 64 * entries.len());
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    s.push_str("  <Collection>\n");
    for e in entries {
        if !plain(e.file, b".-") {
            return Err(format!(
                "file name {:?} must be ASCII letters, digits, '_', '.' or '-'",
                e.file
            ));
        }
        if !e.time.is_finite() {
            return Err(format!("time {} of {} is not finite", e.time, e.file));
        }
        // `{:?}` of an f64 is its shortest exact decimal, which XML readers parse back exactly.
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{:?}\" group=\"\" part=\"{}\" file=\"{}\"/>",
            e.time, e.part, e.file
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    Ok(s.into_bytes())
}

/// Writes the collection `entries` to `path` atomically, replacing the previous one.
pub fn write_pvd(path: &Path, entries: &[PvdEntry]) -> Result<()> {
    let bytes = encode_pvd(entries).map_err(|reason| IoError::InvalidData {
        path: path.to_path_buf(),
        reason,
    })?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::scratch;

    /// The point data of `vtk`'s only piece, by name.
    fn arrays(vtk: Vtk) -> (Vec<f32>, Vec<(String, IOBuffer)>) {
        let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
            panic!("not an unstructured grid");
        };
        let piece = pieces
            .into_iter()
            .next()
            .unwrap()
            .into_loaded_piece_data(None)
            .unwrap();
        let pts = piece.points.cast_into::<f32>().unwrap();
        let data = piece
            .data
            .point
            .into_iter()
            .map(|a| match a {
                Attribute::DataArray(d) => (d.name, d.data),
                Attribute::Field { name, .. } => panic!("field {name}"),
            })
            .collect();
        (pts, data)
    }

    #[test]
    fn round_trips_through_vtkio() {
        let dir = scratch("vtu-roundtrip");
        let path = dir.path().join("particles_0001.vtu");
        let x = [[0.0, 1.0, 2.0], [-1.5, 0.25, 1e-3], [3.0, 4.0, 5.0]];
        let v: Vec<f32> = (0..9).map(|i| i as f32 * 0.5).collect();
        let t: Vec<f32> = (0..27).map(|i| -(i as f32)).collect();
        let id = [7u32, u32::MAX, 0];
        let mat = [0u8, 2, 1];
        let arrays_in = [
            VtkArray {
                name: "velocity",
                values: VtkValues::Float {
                    components: 3,
                    values: &v,
                },
            },
            VtkArray {
                name: "id",
                values: VtkValues::UInt(&id),
            },
            VtkArray {
                name: "material",
                values: VtkValues::UChar(&mat),
            },
            VtkArray {
                name: "stress",
                values: VtkValues::Float {
                    components: 9,
                    values: &t,
                },
            },
        ];
        let p = VtkPoints {
            positions: &x,
            arrays: &arrays_in,
        };
        write_vtu(&path, &p).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("format=\"binary\""), "{text}");
        let (pts, data) = arrays(Vtk::import(&path).unwrap());
        assert_eq!(pts, x.iter().flatten().copied().collect::<Vec<_>>());
        let names: Vec<&str> = data.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["velocity", "id", "material", "stress"]);
        assert_eq!(data[0].1, IOBuffer::F32(v));
        assert_eq!(data[1].1, IOBuffer::U32(id.to_vec()));
        assert_eq!(data[2].1, IOBuffer::U8(mat.to_vec()));
        assert_eq!(data[3].1, IOBuffer::F32(t));
    }

    #[test]
    fn inconsistent_arrays_are_refused_naming_them() {
        let x = [[0.0; 3]; 2];
        let one = [1.0f32];
        let cases: [(VtkArray, &str); 4] = [
            (
                VtkArray {
                    name: "J",
                    values: VtkValues::Float {
                        components: 1,
                        values: &one,
                    },
                },
                "'J' has 1 values",
            ),
            (
                VtkArray {
                    name: "two words",
                    values: VtkValues::UInt(&[1, 2]),
                },
                "\"two words\"",
            ),
            (
                VtkArray {
                    name: "m",
                    values: VtkValues::Float {
                        components: 2,
                        values: &[0.0; 4],
                    },
                },
                "2 components",
            ),
            (
                VtkArray {
                    name: "",
                    values: VtkValues::UChar(&[0, 0]),
                },
                "\"\"",
            ),
        ];
        for (a, needle) in cases {
            let arrays = [a];
            let p = VtkPoints {
                positions: &x,
                arrays: &arrays,
            };
            let e = encode_vtu(&p).unwrap_err();
            assert!(e.contains(needle), "{e} lacks {needle}");
        }
        let dup = [
            VtkArray {
                name: "id",
                values: VtkValues::UInt(&[1, 2]),
            },
            VtkArray {
                name: "id",
                values: VtkValues::UInt(&[1, 2]),
            },
        ];
        let p = VtkPoints {
            positions: &x,
            arrays: &dup,
        };
        assert!(encode_vtu(&p).unwrap_err().contains("two arrays"));
    }

    #[test]
    fn collection_lists_files_with_exact_times() {
        let entries = [
            PvdEntry {
                time: 0.0,
                file: "particles_0000.vtu",
                part: 0,
            },
            PvdEntry {
                time: 1.0 / 24.0,
                file: "particles_0001.vtu",
                part: 0,
            },
        ];
        let text = String::from_utf8(encode_pvd(&entries).unwrap()).unwrap();
        assert!(text.contains("type=\"Collection\""));
        assert!(
            text.contains("timestep=\"0.0\" group=\"\" part=\"0\" file=\"particles_0000.vtu\"")
        );
        let t: f64 = text
            .split("timestep=\"")
            .nth(2)
            .and_then(|s| s.split('"').next())
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(t, 1.0 / 24.0);
        let bad = [PvdEntry {
            time: 0.0,
            file: "a\"b.vtu",
            part: 0,
        }];
        assert!(encode_pvd(&bad).unwrap_err().contains("a\\\"b.vtu"));
        let nan = [PvdEntry {
            time: f64::NAN,
            file: "a.vtu",
            part: 0,
        }];
        assert!(encode_pvd(&nan).is_err());
    }
}
