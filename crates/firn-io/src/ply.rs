//! Binary little-endian PLY point clouds of particles, readable by Houdini, Blender and
//! ParaView, plus a small reader for tests and tools.
//!
//! Layout written by [`encode_ply`] (one `vertex` element, one record per particle):
//!
//! ```text
//! ply
//! format binary_little_endian 1.0
//! comment written by firn
//! element vertex N
//! property float x      (metres)
//! property float y
//! property float z
//! property float vx     (metres per second)
//! property float vy
//! property float vz
//! property uint body
//! property uint id          (stable particle id: follows the particle from frame to frame)
//! property uchar material   (index into the `comment material K NAME` lines)
//! property float <name> (one per ScalarColumn)
//! end_header
//! ```

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::write_atomic;
use crate::error::{IoError, Result};

/// One named per-particle scalar property column (f32), e.g. "J" or "damage".
#[derive(Debug, Clone, Copy)]
pub struct ScalarColumn<'a> {
    /// Property name written to the header; non-empty ASCII without whitespace, unique.
    pub name: &'a str,
    /// One value per particle, in the column's own units.
    pub values: &'a [f32],
}

/// Particle data to write; positions and velocities in metres and m/s. 2D data is written with z = 0.
#[derive(Debug, Clone, Copy)]
pub struct PlyParticles<'a> {
    /// Particle positions (metres).
    pub positions: &'a [[f32; 3]],
    /// Particle velocities (metres per second), same length as `positions`.
    pub velocities: &'a [[f32; 3]],
    /// Body / object index of each particle, same length as `positions`.
    pub body_id: &'a [u32],
    /// Stable particle id of each particle (the same particle has the same id in every
    /// frame), same length as `positions`.
    pub id: &'a [u32],
    /// Material index of each particle (into `materials`), same length as `positions`.
    pub material: &'a [u8],
    /// Material names, written as `comment material K NAME` header lines.
    pub materials: &'a [&'a str],
    /// Extra per-particle scalar columns, each the same length as `positions`.
    pub scalars: &'a [ScalarColumn<'a>],
}

/// Names of the fixed properties, in file order; scalar columns may not reuse them.
const FIXED_NAMES: [&str; 9] = ["x", "y", "z", "vx", "vy", "vz", "body", "id", "material"];
/// Bytes per particle of the fixed properties (six f32, two u32, one u8).
const FIXED_BYTES: usize = 33;

/// Encodes particles as a binary little-endian PLY file image.
///
/// Returns an error message if any column's length differs from `positions.len()` or a scalar
/// column name is empty, contains whitespace / non-ASCII, or is duplicated.
pub fn encode_ply(p: &PlyParticles) -> std::result::Result<Vec<u8>, String> {
    let n = p.positions.len();
    if p.velocities.len() != n {
        return Err(format!(
            "velocities has {} entries but positions has {n}",
            p.velocities.len()
        ));
    }
    if p.body_id.len() != n {
        return Err(format!(
            "body_id has {} entries but positions has {n}",
            p.body_id.len()
        ));
    }
    if p.id.len() != n {
        return Err(format!(
            "id has {} entries but positions has {n}",
            p.id.len()
        ));
    }
    if p.material.len() != n {
        return Err(format!(
            "material has {} entries but positions has {n}",
            p.material.len()
        ));
    }
    if let Some(&m) = p
        .material
        .iter()
        .find(|&&m| m as usize >= p.materials.len())
    {
        return Err(format!(
            "material index {m} has no name ({} material names given)",
            p.materials.len()
        ));
    }
    if let Some(m) = p
        .materials
        .iter()
        .find(|m| m.is_empty() || !m.bytes().all(|b| b.is_ascii_graphic()))
    {
        return Err(format!(
            "material name {m:?} must be non-empty ASCII without whitespace"
        ));
    }
    for (k, col) in p.scalars.iter().enumerate() {
        if col.values.len() != n {
            return Err(format!(
                "scalar column '{}' has {} entries but positions has {n}",
                col.name,
                col.values.len()
            ));
        }
        if col.name.is_empty() || !col.name.bytes().all(|b| b.is_ascii_graphic()) {
            return Err(format!(
                "scalar column name {:?} must be non-empty ASCII without whitespace",
                col.name
            ));
        }
        if FIXED_NAMES.contains(&col.name) || p.scalars[..k].iter().any(|c| c.name == col.name) {
            return Err(format!("duplicate property name '{}'", col.name));
        }
    }

    let mut header = String::with_capacity(256);
    header.push_str("ply\nformat binary_little_endian 1.0\ncomment written by firn\n");
    for (k, m) in p.materials.iter().enumerate() {
        let _ = writeln!(header, "comment material {k} {m}");
    }
    let _ = writeln!(header, "element vertex {n}");
    for name in &FIXED_NAMES[..6] {
        let _ = writeln!(header, "property float {name}");
    }
    header.push_str("property uint body\nproperty uint id\nproperty uchar material\n");
    for col in p.scalars {
        let _ = writeln!(header, "property float {}", col.name);
    }
    header.push_str("end_header\n");

    let stride = FIXED_BYTES + 4 * p.scalars.len();
    let body_len = n
        .checked_mul(stride)
        .ok_or_else(|| "particle count overflows the file size".to_string())?;
    let mut buf = Vec::with_capacity(header.len() + body_len);
    buf.extend_from_slice(header.as_bytes());
    let start = buf.len();
    buf.resize(start + body_len, 0);

    let records = buf[start..].chunks_exact_mut(stride);
    let fixed = p
        .positions
        .iter()
        .zip(p.velocities)
        .zip(p.body_id)
        .zip(p.id)
        .zip(p.material);
    for (rec, ((((x, v), &b), &id), &m)) in records.zip(fixed) {
        rec[FIXED_BYTES - 1] = m;
        let mut words = rec[..FIXED_BYTES].chunks_exact_mut(4);
        for value in [x[0], x[1], x[2], v[0], v[1], v[2]] {
            if let Some(w) = words.next() {
                w.copy_from_slice(&value.to_le_bytes());
            }
        }
        for value in [b, id] {
            if let Some(w) = words.next() {
                w.copy_from_slice(&value.to_le_bytes());
            }
        }
    }
    // Scalar columns: one pass per column keeps each inner loop a simple strided store.
    for (k, col) in p.scalars.iter().enumerate() {
        let off = FIXED_BYTES + 4 * k;
        let records = buf[start..].chunks_exact_mut(stride);
        for (rec, &value) in records.zip(col.values) {
            rec[off..off + 4].copy_from_slice(&value.to_le_bytes());
        }
    }
    Ok(buf)
}

/// Writes particles to `path` as binary little-endian PLY, atomically (see [`write_atomic`]).
pub fn write_ply(path: &Path, p: &PlyParticles) -> Result<()> {
    let bytes = encode_ply(p).map_err(|reason| IoError::InvalidData {
        path: path.to_path_buf(),
        reason,
    })?;
    write_atomic(path, &bytes)
}

/// Parsed PLY for tests and tools: the `vertex` element as one `f64` column per property.
///
/// Every supported property type (`float`, `double`, `int`, `uint`, `short`, `ushort`,
/// `char`, `uchar` and their `int32`-style aliases) converts to `f64` exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct PlyData {
    /// Property names of the vertex element, in file order.
    pub names: Vec<String>,
    /// One column per entry of `names`, each `count` long, values converted to `f64`.
    pub columns: Vec<Vec<f64>>,
    /// Number of vertices (particles).
    pub count: usize,
    /// The header's `comment` lines, without the `comment ` prefix.
    pub comments: Vec<String>,
}

impl PlyData {
    /// The column of the property called `name`, if present.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }
}

/// Reads a binary little-endian PLY file's `vertex` element (see [`decode_ply`] for what is
/// supported); errors name the file.
pub fn read_ply(path: &Path) -> Result<PlyData> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    decode_ply(&bytes).map_err(|reason| IoError::Ply {
        path: path.to_path_buf(),
        reason,
    })
}

/// A PLY scalar property type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ScalarType {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl ScalarType {
    /// Parses a PLY type name, including the `int32`-style aliases.
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }

    /// Size in bytes.
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }

    /// Decodes one little-endian value from `b` (exactly `size()` bytes).
    fn read(self, b: &[u8]) -> f64 {
        let a4 = |b: &[u8]| [b[0], b[1], b[2], b[3]];
        match self {
            Self::I8 => f64::from(b[0] as i8),
            Self::U8 => f64::from(b[0]),
            Self::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Self::I32 => f64::from(i32::from_le_bytes(a4(b))),
            Self::U32 => f64::from(u32::from_le_bytes(a4(b))),
            Self::F32 => f64::from(f32::from_le_bytes(a4(b))),
            Self::F64 => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        }
    }
}

/// One `element` declaration of a header.
struct Element {
    name: String,
    count: usize,
    props: Vec<(String, ScalarType)>,
}

impl Element {
    /// Bytes per record.
    fn stride(&self) -> usize {
        self.props.iter().map(|(_, t)| t.size()).sum()
    }
}

/// Parses an in-memory binary little-endian PLY image and returns its `vertex` element.
///
/// Supports any number of elements with scalar properties (non-vertex elements are skipped);
/// rejects ASCII / big-endian formats, list properties, unknown types, and truncated or
/// over-long data with a descriptive message.
pub fn decode_ply(bytes: &[u8]) -> std::result::Result<PlyData, String> {
    let mut pos = 0usize;
    let mut next_line = || -> std::result::Result<&str, String> {
        let rest = &bytes[pos..];
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| "header ended without an 'end_header' line".to_string())?;
        pos += end + 1;
        let line = std::str::from_utf8(&rest[..end])
            .map_err(|_| "header contains non-UTF-8 text".to_string())?;
        Ok(line.strip_suffix('\r').unwrap_or(line))
    };

    if next_line().ok() != Some("ply") {
        return Err("missing 'ply' magic line".to_string());
    }
    let mut elements: Vec<Element> = Vec::new();
    let mut comments = Vec::new();
    let mut format_seen = false;
    loop {
        let line = next_line()?;
        let mut words = line.split_ascii_whitespace();
        match words.next() {
            None => {}
            Some("end_header") => break,
            Some("comment") => {
                let text = line.trim_start().strip_prefix("comment").unwrap_or("");
                comments.push(text.strip_prefix(' ').unwrap_or(text).to_string());
            }
            Some("obj_info") => {}
            Some("format") => {
                let fmt = words.next().unwrap_or("");
                let ver = words.next().unwrap_or("");
                if fmt != "binary_little_endian" {
                    return Err(format!(
                        "unsupported format '{fmt}' (only binary_little_endian 1.0 is supported)"
                    ));
                }
                if ver != "1.0" {
                    return Err(format!("unsupported PLY version '{ver}' (expected 1.0)"));
                }
                format_seen = true;
            }
            Some("element") => {
                let name = words
                    .next()
                    .ok_or_else(|| format!("element line without a name: '{line}'"))?;
                let count = words
                    .next()
                    .and_then(|c| c.parse::<usize>().ok())
                    .ok_or_else(|| format!("element line without a valid count: '{line}'"))?;
                elements.push(Element {
                    name: name.to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| format!("property before any element: '{line}'"))?;
                let ty = words.next().unwrap_or("");
                if ty == "list" {
                    return Err(format!(
                        "list property in element '{}' is not supported: '{line}'",
                        el.name
                    ));
                }
                let ty_parsed = ScalarType::parse(ty)
                    .ok_or_else(|| format!("unknown property type '{ty}': '{line}'"))?;
                let name = words
                    .next()
                    .ok_or_else(|| format!("property line without a name: '{line}'"))?;
                el.props.push((name.to_string(), ty_parsed));
            }
            Some(other) => return Err(format!("unexpected header keyword '{other}'")),
        }
    }
    if !format_seen {
        return Err("missing 'format' line".to_string());
    }

    let data = &bytes[pos..];
    let mut offset = 0usize;
    let mut vertex: Option<PlyData> = None;
    for el in &elements {
        let stride = el.stride();
        let len = el
            .count
            .checked_mul(stride)
            .ok_or_else(|| format!("element '{}' size overflows", el.name))?;
        let end = offset
            .checked_add(len)
            .filter(|&e| e <= data.len())
            .ok_or_else(|| {
                format!(
                    "data truncated: element '{}' needs {len} bytes at offset {offset}, file has {}",
                    el.name,
                    data.len()
                )
            })?;
        if el.name == "vertex" && vertex.is_none() {
            let block = &data[offset..end];
            let mut columns = Vec::with_capacity(el.props.len());
            let mut field = 0usize;
            for &(_, ty) in &el.props {
                let size = ty.size();
                let column: Vec<f64> = if stride == 0 {
                    vec![0.0; el.count]
                } else {
                    block
                        .chunks_exact(stride)
                        .map(|rec| ty.read(&rec[field..field + size]))
                        .collect()
                };
                columns.push(column);
                field += size;
            }
            vertex = Some(PlyData {
                names: el.props.iter().map(|(n, _)| n.clone()).collect(),
                columns,
                count: el.count,
                comments: comments.clone(),
            });
        }
        offset = end;
    }
    if offset != data.len() {
        return Err(format!(
            "{} unexpected trailing bytes after the declared data",
            data.len() - offset
        ));
    }
    vertex.ok_or_else(|| "no 'vertex' element".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::scratch;

    const MATS: [&str; 2] = ["fluid", "snow"];

    /// Alternating material indices.
    fn mat(n: usize) -> Vec<u8> {
        (0..n).map(|i| (i % 2) as u8).collect()
    }

    /// Particle ids, descending from near `u32::MAX` (exercises the full width).
    fn ids(n: usize) -> Vec<u32> {
        (0..n as u32).map(|i| u32::MAX - 3 * i).collect()
    }

    /// Positions, velocities, body ids, J and damage columns.
    type Sample = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>, Vec<f32>, Vec<f32>);

    fn sample(n: usize) -> Sample {
        let x = (0..n)
            .map(|i| [i as f32 * 0.5, -(i as f32), 1.0e-3 * i as f32])
            .collect();
        let v = (0..n).map(|i| [1.0, i as f32 * 0.25, -2.5]).collect();
        let b = (0..n)
            .map(|i| (i % 3) as u32 + 4_000_000_000 * (i == 1) as u32)
            .collect();
        let j = (0..n).map(|i| 1.0 - 0.01 * i as f32).collect();
        let d = (0..n).map(|i| (i as f32).sqrt()).collect();
        (x, v, b, j, d)
    }

    #[test]
    fn header_text_is_exact() {
        let (x, v, b, j, d) = sample(3);
        let scalars = [
            ScalarColumn {
                name: "J",
                values: &j,
            },
            ScalarColumn {
                name: "damage",
                values: &d,
            },
        ];
        let p = PlyParticles {
            positions: &x,
            velocities: &v,
            body_id: &b,
            id: &ids(x.len()),
            material: &mat(x.len()),
            materials: &MATS,
            scalars: &scalars,
        };
        let bytes = encode_ply(&p).unwrap();
        let expected = "ply\n\
            format binary_little_endian 1.0\n\
            comment written by firn\n\
            comment material 0 fluid\n\
            comment material 1 snow\n\
            element vertex 3\n\
            property float x\n\
            property float y\n\
            property float z\n\
            property float vx\n\
            property float vy\n\
            property float vz\n\
            property uint body\n\
            property uint id\n\
            property uchar material\n\
            property float J\n\
            property float damage\n\
            end_header\n";
        assert_eq!(&bytes[..expected.len()], expected.as_bytes());
        assert_eq!(bytes.len(), expected.len() + 3 * (33 + 8));
        // First record, byte-exact: x = (0, -0, 0), v = (1, 0, -2.5), body 0, id u32::MAX,
        // J 1, damage 0.
        let rec = &bytes[expected.len()..expected.len() + 41];
        assert_eq!(&rec[12..16], &1.0f32.to_le_bytes());
        assert_eq!(&rec[20..24], &(-2.5f32).to_le_bytes());
        assert_eq!(&rec[28..32], &u32::MAX.to_le_bytes());
        assert_eq!(rec[32], 0, "material of particle 0");
        assert_eq!(&rec[33..37], &1.0f32.to_le_bytes());
        assert_eq!(bytes[expected.len() + 41 + 32], 1, "material of particle 1");
    }

    #[test]
    fn round_trip_through_file() {
        let dir = scratch("ply-roundtrip");
        let path = dir.path().join("frame_0001.ply");
        let (x, v, b, j, d) = sample(257);
        let scalars = [
            ScalarColumn {
                name: "J",
                values: &j,
            },
            ScalarColumn {
                name: "damage",
                values: &d,
            },
        ];
        let p = PlyParticles {
            positions: &x,
            velocities: &v,
            body_id: &b,
            id: &ids(x.len()),
            material: &mat(x.len()),
            materials: &MATS,
            scalars: &scalars,
        };
        write_ply(&path, &p).unwrap();
        let data = read_ply(&path).unwrap();
        assert_eq!(data.count, 257);
        assert_eq!(
            data.names,
            [
                "x", "y", "z", "vx", "vy", "vz", "body", "id", "material", "J", "damage"
            ]
        );
        assert_eq!(
            data.comments,
            ["written by firn", "material 0 fluid", "material 1 snow"]
        );
        for i in 0..257 {
            for k in 0..3 {
                assert_eq!(data.columns[k][i], f64::from(x[i][k]));
                assert_eq!(data.columns[3 + k][i], f64::from(v[i][k]));
            }
            assert_eq!(data.column("body").unwrap()[i], f64::from(b[i]));
            assert_eq!(data.column("id").unwrap()[i], f64::from(ids(257)[i]));
            assert_eq!(data.column("material").unwrap()[i], (i % 2) as f64);
            assert_eq!(data.column("J").unwrap()[i], f64::from(j[i]));
            assert_eq!(data.column("damage").unwrap()[i], f64::from(d[i]));
        }
        assert_eq!(data.column("body").unwrap()[1], 4_000_000_001.0);
        assert!(data.column("nope").is_none());
    }

    #[test]
    fn empty_cloud_round_trips() {
        let p = PlyParticles {
            positions: &[],
            velocities: &[],
            body_id: &[],
            id: &[],
            material: &mat(0),
            materials: &MATS,
            scalars: &[],
        };
        let data = decode_ply(&encode_ply(&p).unwrap()).unwrap();
        assert_eq!(data.count, 0);
        assert_eq!(data.names.len(), 9);
        assert!(data.columns.iter().all(Vec::is_empty));
    }

    #[test]
    fn length_mismatch_is_an_error() {
        let (x, v, b, j, _) = sample(4);
        let short = &j[..3];
        let scalars = [ScalarColumn {
            name: "J",
            values: short,
        }];
        let p = PlyParticles {
            positions: &x,
            velocities: &v,
            body_id: &b,
            id: &ids(x.len()),
            material: &mat(x.len()),
            materials: &MATS,
            scalars: &scalars,
        };
        let err = encode_ply(&p).unwrap_err();
        assert!(
            err.contains("'J'") && err.contains('3') && err.contains('4'),
            "{err}"
        );

        let p = PlyParticles {
            positions: &x,
            velocities: &v[..2],
            body_id: &b,
            id: &ids(x.len()),
            material: &mat(x.len()),
            materials: &MATS,
            scalars: &[],
        };
        assert!(encode_ply(&p).unwrap_err().contains("velocities"));
        let p = PlyParticles {
            positions: &x,
            velocities: &v,
            body_id: &b[..1],
            id: &ids(x.len()),
            material: &mat(x.len()),
            materials: &MATS,
            scalars: &[],
        };
        assert!(encode_ply(&p).unwrap_err().contains("body_id"));
        let p = PlyParticles {
            body_id: &b,
            id: &ids(3),
            ..p
        };
        assert!(encode_ply(&p).unwrap_err().contains("id has 3"));

        let dir = scratch("ply-mismatch");
        let path = dir.path().join("bad.ply");
        let err = write_ply(&path, &p).unwrap_err();
        assert!(matches!(err, IoError::InvalidData { .. }));
        assert!(err.to_string().contains("bad.ply"), "{err}");
        assert!(!path.exists());
    }

    #[test]
    fn material_without_a_name_is_an_error() {
        let (x, v, b, _, _) = sample(3);
        let p = PlyParticles {
            positions: &x,
            velocities: &v,
            body_id: &b,
            id: &ids(x.len()),
            material: &[0, 2, 1],
            materials: &MATS,
            scalars: &[],
        };
        assert!(encode_ply(&p).unwrap_err().contains("material index 2"));
        let p = PlyParticles {
            materials: &["fluid", "wet sand"],
            material: &mat(3),
            ..p
        };
        assert!(encode_ply(&p).unwrap_err().contains("wet sand"));
    }

    #[test]
    fn bad_column_names_are_errors() {
        let (x, v, b, j, _) = sample(2);
        for name in ["", "my J", "x", "body", "id", "dup"] {
            let cols = [
                ScalarColumn {
                    name: "dup",
                    values: &j,
                },
                ScalarColumn { name, values: &j },
            ];
            let p = PlyParticles {
                positions: &x,
                velocities: &v,
                body_id: &b,
                id: &ids(x.len()),
                material: &mat(x.len()),
                materials: &MATS,
                scalars: &cols,
            };
            assert!(encode_ply(&p).is_err(), "name {name:?} accepted");
        }
    }

    #[test]
    fn reads_other_scalar_types_and_skips_other_elements() {
        let mut bytes = b"ply\r\nformat binary_little_endian 1.0\r\nobj_info x\r\n\
            element face 1\r\nproperty int32 a\r\n\
            element vertex 2\r\nproperty uchar r\r\nproperty int i\r\nproperty double d\r\n\
            property short s\r\nend_header\r\n"
            .to_vec();
        bytes.extend_from_slice(&(-7i32).to_le_bytes()); // face a
        for (r, i, d, s) in [(255u8, -3i32, 0.1f64, -2i16), (1, 9, 2.5, 300)] {
            bytes.push(r);
            bytes.extend_from_slice(&i.to_le_bytes());
            bytes.extend_from_slice(&d.to_le_bytes());
            bytes.extend_from_slice(&s.to_le_bytes());
        }
        let data = decode_ply(&bytes).unwrap();
        assert_eq!(data.names, ["r", "i", "d", "s"]);
        assert_eq!(data.columns[0], [255.0, 1.0]);
        assert_eq!(data.columns[1], [-3.0, 9.0]);
        assert_eq!(data.columns[2], [0.1, 2.5]);
        assert_eq!(data.columns[3], [-2.0, 300.0]);
    }

    #[test]
    fn rejects_unsupported_input_clearly() {
        let cases: [(&[u8], &str); 7] = [
            (b"hello\n", "magic"),
            (
                b"ply\nformat ascii 1.0\nelement vertex 0\nend_header\n",
                "ascii",
            ),
            (
                b"ply\nformat binary_big_endian 1.0\nend_header\n",
                "binary_big_endian",
            ),
            (
                b"ply\nformat binary_little_endian 1.0\nelement face 0\n\
                  property list uchar int vertex_indices\nend_header\n",
                "list",
            ),
            (
                b"ply\nformat binary_little_endian 1.0\nelement vertex 1\n\
                  property half h\nend_header\n",
                "half",
            ),
            (
                b"ply\nformat binary_little_endian 1.0\nelement vertex 2\n\
                  property float x\nend_header\n\0\0\0\0",
                "truncated",
            ),
            (b"ply\nformat binary_little_endian 1.0\n", "end_header"),
        ];
        for (bytes, needle) in cases {
            let err = decode_ply(bytes).unwrap_err();
            assert!(err.contains(needle), "expected {needle:?} in {err:?}");
        }
        let trailing = b"ply\nformat binary_little_endian 1.0\nelement vertex 0\n\
            property float x\nend_header\nXX";
        assert!(decode_ply(trailing).unwrap_err().contains("trailing"));
        let no_vertex = b"ply\nformat binary_little_endian 1.0\nend_header\n";
        assert!(decode_ply(no_vertex).unwrap_err().contains("vertex"));
    }

    #[test]
    fn read_errors_name_the_path() {
        let dir = scratch("ply-readerr");
        let missing = dir.path().join("missing.ply");
        let err = read_ply(&missing).unwrap_err();
        assert!(matches!(err, IoError::Read { .. }));
        assert!(err.to_string().contains("missing.ply"), "{err}");

        let bad = dir.path().join("ascii.ply");
        std::fs::write(&bad, b"ply\nformat ascii 1.0\nend_header\n").unwrap();
        let err = read_ply(&bad).unwrap_err();
        assert!(matches!(err, IoError::Ply { .. }));
        let msg = err.to_string();
        assert!(
            msg.contains("ascii.ply") && msg.contains("unsupported format"),
            "{msg}"
        );
    }
}
