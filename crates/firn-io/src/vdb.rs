//! An OpenVDB (`.vdb`) writer for sparse float and vector volumes, written from the format as
//! OpenVDB 10's own io code reads it (`io/Archive.cc`, `io/Compression.h`, `tree/RootNode.h`,
//! `tree/InternalNode.h`, `tree/LeafNode.h`, `math/Maps.h`, `MetaMap.cc`).
//!
//! # What is written
//!
//! A file (all integers and floats little-endian) is
//!
//! * the archive header: magic `0x56444220` as an `i64`, file format version 224 (OpenVDB 9/10),
//!   library version 10.0, the "has grid offsets" flag (1), and a 36-character uuid. The uuid
//!   is derived from the file's grids (same content, same uuid) so frames are reproducible;
//! * an empty file-level metadata map and the grid count;
//! * per grid: the grid descriptor (unique name, tree type `Tree_float_5_4_3` or
//!   `Tree_vec3s_5_4_3`, empty instance parent, then the absolute byte offsets of the grid,
//!   its leaf buffers and its end), the per-grid compression flags, the grid metadata
//!   (`class`, `creator`, `file_bbox_min/max`, `file_compression`, `file_voxel_count`, `name`
//!   and for vector grids `vector_type`, in name order as OpenVDB's `std::map` stores them),
//!   the transform (`UniformScaleTranslateMap`: translation, scale, voxel size, inverse scale,
//!   inverse scale squared, inverse twice scale, each three `f64`), the topology and the leaf
//!   buffers.
//!
//! The tree is OpenVDB's standard 5-4-3 configuration: the root holds a sorted table of tiles
//! and 32^3 internal nodes (4096 voxels a side, keyed by their origin, so negative coordinates
//! and data far apart are just more root entries); each 32^3 node holds 16^3 internal nodes
//! (128 voxels a side), each of which holds 8^3 leaves. Internal nodes write their child mask,
//! value (active tile) mask and tile values; leaves write their value mask in the topology and
//! again, with their voxel values, in the buffer section.
//!
//! Value arrays use OpenVDB's per-node mask compression (`COMPRESS_ACTIVE_MASK`, file version
//! 222 and later): a one-byte code, up to two inactive values and a selection mask, then only
//! the active values, so a node whose inactive values are `±background` (a fog volume or a
//! flood-filled level set) costs only its active values. [`VdbCompression::Zip`] additionally
//! zlib-compresses each of those arrays (`COMPRESS_ZIP`; a chunk that does not shrink is stored
//! raw with a negative length, as OpenVDB does). OpenVDB itself drops zlib for level sets and fog
//! volumes when *it* writes; its reader honours the per-grid flags, so firn applies the chosen
//! compression to every grid. No half floats, no Blosc, no delayed-load metadata and no
//! `file_mem_bytes` (an in-memory size that only OpenVDB can know) are written.
//!
//! # Index convention
//!
//! OpenVDB maps index `(i, j, k)` to the world position `origin + voxel_size * (i, j, k)`:
//! integer indices are voxel *centres*, so a voxel covers `[i - 1/2, i + 1/2) * voxel_size`
//! around it. [`VdbTransform::origin`] is the world position of voxel `(0, 0, 0)`'s centre.

use std::hash::{Hash, Hasher};
use std::path::Path;

use hashbrown::HashMap;

use crate::atomic::write_atomic;
use crate::error::{IoError, Result};

#[path = "vdb_write.rs"]
mod write;
use write::write_grid;
#[cfg(test)]
use write::{classify_inactive, zip_chunk};

/// Voxels along one edge of a leaf node.
pub const LEAF_DIM: i32 = 8;
/// Voxels in a leaf node (8^3).
pub const LEAF_VOXELS: usize = 512;
/// Voxels along one edge of a 16^3 internal node (16 leaves of 8).
const NODE4_DIM: i32 = 128;
/// Voxels along one edge of a 32^3 internal node, the root's children (32 x 128).
const NODE5_DIM: i32 = 4096;
/// OpenVDB's file magic number (`" BDV"`), stored as an `i64`.
const MAGIC: i64 = 0x5644_4220;
/// File format version written (OpenVDB 9 and 10: multi-pass io, no half-grid flag).
pub const FILE_FORMAT_VERSION: u32 = 224;
/// Library version stamped in the header (major, minor).
const LIBRARY_VERSION: (u32, u32) = (10, 0);
/// `COMPRESS_ZIP` bit of the per-grid compression flags.
const COMPRESS_ZIP: u32 = 0x1;
/// `COMPRESS_ACTIVE_MASK` bit of the per-grid compression flags.
const COMPRESS_ACTIVE_MASK: u32 = 0x2;

/// Per-node codes telling the reader how to rebuild inactive values (io/Compression.h).
mod mask_code {
    /// All inactive values are `+background` (or there are none).
    pub const NO_MASK_OR_INACTIVE_VALS: u8 = 0;
    /// All inactive values are `-background`.
    pub const NO_MASK_AND_MINUS_BG: u8 = 1;
    /// All inactive values equal one stored non-background value.
    pub const NO_MASK_AND_ONE_INACTIVE_VAL: u8 = 2;
    /// A selection mask picks `-background` (off) or `+background` (on).
    pub const MASK_AND_NO_INACTIVE_VALS: u8 = 3;
    /// A selection mask picks the stored value (off) or `+background` (on).
    pub const MASK_AND_ONE_INACTIVE_VAL: u8 = 4;
    /// A selection mask picks between two stored values.
    pub const MASK_AND_TWO_INACTIVE_VALS: u8 = 5;
    /// More than two distinct inactive values: every value is stored.
    pub const NO_MASK_AND_ALL_VALS: u8 = 6;
}

/// Index-to-world mapping of a grid: uniform voxels, no rotation (`UniformScaleTranslateMap`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VdbTransform {
    /// Edge length of a voxel (metres); finite and > 0.
    pub voxel_size: f64,
    /// World position of voxel `(0, 0, 0)`'s centre (metres).
    pub origin: [f64; 3],
}

impl VdbTransform {
    /// World position (metres) of the centre of voxel `ijk`: `origin + voxel_size * ijk`.
    pub fn index_to_world(&self, ijk: [i32; 3]) -> [f64; 3] {
        std::array::from_fn(|a| self.origin[a] + self.voxel_size * f64::from(ijk[a]))
    }
}

/// OpenVDB's grid class, stored as the `class` metadata string.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridClass {
    /// Density-like data with background 0 (`"fog volume"`).
    FogVolume,
    /// Narrow-band signed distance, negative inside (`"level set"`).
    LevelSet,
    /// Anything else (`"unknown"`).
    Unknown,
}

impl GridClass {
    /// The metadata string OpenVDB uses for this class.
    pub fn as_str(self) -> &'static str {
        match self {
            GridClass::FogVolume => "fog volume",
            GridClass::LevelSet => "level set",
            GridClass::Unknown => "unknown",
        }
    }
}

/// How a vector grid transforms with the grid (`vector_type` metadata).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VectorType {
    /// Does not transform (colours, tuples).
    Invariant,
    /// Gradients and normals.
    Covariant,
    /// Unit normals.
    CovariantNormalize,
    /// Displacements and velocities: forward transform without translation.
    ContravariantRelative,
    /// Positions: forward transform with translation.
    ContravariantAbsolute,
}

impl VectorType {
    /// The metadata string OpenVDB uses for this vector type.
    pub fn as_str(self) -> &'static str {
        match self {
            VectorType::Invariant => "invariant",
            VectorType::Covariant => "covariant",
            VectorType::CovariantNormalize => "covariant normalize",
            VectorType::ContravariantRelative => "contravariant relative",
            VectorType::ContravariantAbsolute => "contravariant absolute",
        }
    }
}

/// Value compression of the node arrays; every option is lossless.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VdbCompression {
    /// Every value of every node, raw (flags 0).
    None,
    /// Only active values plus a compact description of the inactive ones (flags 0x2).
    ActiveMask,
    /// Active-mask compression, then zlib on each array (flags 0x3, OpenVDB's `zip` codec).
    #[default]
    Zip,
}

impl VdbCompression {
    /// The per-grid flag word OpenVDB stores.
    fn flags(self) -> u32 {
        match self {
            VdbCompression::None => 0,
            VdbCompression::ActiveMask => COMPRESS_ACTIVE_MASK,
            VdbCompression::Zip => COMPRESS_ACTIVE_MASK | COMPRESS_ZIP,
        }
    }

    /// The `file_compression` metadata string OpenVDB writes for these flags.
    fn description(self) -> &'static str {
        match self {
            VdbCompression::None => "none",
            VdbCompression::ActiveMask => "active values",
            VdbCompression::Zip => "zip + active values",
        }
    }
}

mod sealed {
    /// Prevents outside implementations of [`super::VdbValue`].
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for [f32; 3] {}
}

/// A voxel value type OpenVDB stores: `f32` (`FloatGrid`) or `[f32; 3]` (`Vec3SGrid`).
pub trait VdbValue: Copy + PartialEq + std::fmt::Debug + sealed::Sealed {
    /// OpenVDB's tree type name for the standard 5-4-3 tree of this value type.
    const TREE_TYPE: &'static str;
    /// The zero value (written into internal-node slots that hold a child).
    const ZERO: Self;
    /// The negated value (`-background` for level sets).
    fn negate(self) -> Self;
    /// Whether every component is finite.
    fn is_finite(self) -> bool;
    /// Appends the little-endian bytes of the value.
    fn put(self, out: &mut Vec<u8>);
    /// Bytes [`VdbValue::put`] appends.
    const BYTES: usize;
    /// The value whose bytes [`VdbValue::put`] wrote (`b` holds exactly [`VdbValue::BYTES`]).
    fn get(b: &[u8]) -> Self;
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

impl VdbValue for f32 {
    const TREE_TYPE: &'static str = "Tree_float_5_4_3";
    const ZERO: Self = 0.0;
    fn negate(self) -> Self {
        -self
    }
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn put(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    const BYTES: usize = 4;
    fn get(b: &[u8]) -> Self {
        f32_at(b, 0)
    }
}

impl VdbValue for [f32; 3] {
    const TREE_TYPE: &'static str = "Tree_vec3s_5_4_3";
    const ZERO: Self = [0.0; 3];
    fn negate(self) -> Self {
        self.map(|c| -c)
    }
    fn is_finite(self) -> bool {
        self.iter().all(|c| c.is_finite())
    }
    fn put(self, out: &mut Vec<u8>) {
        for c in self {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    const BYTES: usize = 12;
    fn get(b: &[u8]) -> Self {
        [f32_at(b, 0), f32_at(b, 4), f32_at(b, 8)]
    }
}

/// A bit mask of `W` 64-bit words (bit `n` is bit `n % 64` of word `n / 64`), as OpenVDB saves it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NodeMask<const W: usize>(pub [u64; W]);

impl<const W: usize> NodeMask<W> {
    /// An all-off mask.
    pub const EMPTY: Self = NodeMask([0; W]);

    /// Whether bit `n` is on.
    #[inline]
    pub fn is_on(&self, n: usize) -> bool {
        self.0[n >> 6] >> (n & 63) & 1 == 1
    }

    /// Switches bit `n` on.
    #[inline]
    pub fn set_on(&mut self, n: usize) {
        self.0[n >> 6] |= 1 << (n & 63);
    }

    /// Switches bit `n` off.
    #[inline]
    pub fn set_off(&mut self, n: usize) {
        self.0[n >> 6] &= !(1 << (n & 63));
    }

    /// Number of bits on.
    pub fn count_on(&self) -> usize {
        self.0.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Indices of the bits that are on, ascending.
    pub fn iter_on(&self) -> impl Iterator<Item = usize> + '_ {
        self.0.iter().enumerate().flat_map(|(w, &word)| {
            let mut bits = word;
            std::iter::from_fn(move || {
                if bits == 0 {
                    return None;
                }
                let b = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                Some(w * 64 + b)
            })
        })
    }

    /// Appends the mask's words, little-endian.
    pub(crate) fn put(&self, out: &mut Vec<u8>) {
        for w in self.0 {
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
}

/// Value mask of a leaf (8^3 bits).
pub type LeafMask = NodeMask<8>;

/// Offset of voxel `ijk` inside its leaf: `x` most significant, as `LeafNode::coordToOffset`.
#[inline]
pub fn leaf_offset(ijk: [i32; 3]) -> usize {
    (((ijk[0] & 7) << 6) | ((ijk[1] & 7) << 3) | (ijk[2] & 7)) as usize
}

/// Origin of the leaf containing voxel `ijk` (each component rounded down to a multiple of 8).
#[inline]
pub fn leaf_origin(ijk: [i32; 3]) -> [i32; 3] {
    ijk.map(|c| c & !(LEAF_DIM - 1))
}

/// Slot of the 16^3 node's child (8^3 leaf or tile) containing voxel `ijk`.
#[inline]
fn node4_slot(ijk: [i32; 3]) -> usize {
    let s = |c: i32| ((c & (NODE4_DIM - 1)) >> 3) as usize;
    (s(ijk[0]) << 8) | (s(ijk[1]) << 4) | s(ijk[2])
}

/// Slot of the 32^3 node's child (16^3 node or tile) containing voxel `ijk`.
#[inline]
fn node5_slot(ijk: [i32; 3]) -> usize {
    let s = |c: i32| ((c & (NODE5_DIM - 1)) >> 7) as usize;
    (s(ijk[0]) << 10) | (s(ijk[1]) << 5) | s(ijk[2])
}

/// Origin of the root child (32^3 node) containing voxel `ijk`: the root table key.
#[inline]
fn root_key(ijk: [i32; 3]) -> [i32; 3] {
    ijk.map(|c| c & !(NODE5_DIM - 1))
}

/// One 8^3 block of voxels: values (active and inactive) and the active flags.
#[derive(Debug, Clone, PartialEq)]
pub struct LeafBlock<T> {
    /// Voxel values indexed by [`leaf_offset`].
    pub values: [T; LEAF_VOXELS],
    /// Which voxels are active.
    pub active: LeafMask,
}

impl<T: VdbValue> LeafBlock<T> {
    /// A block of inactive voxels holding `fill`.
    pub fn filled(fill: T) -> Self {
        LeafBlock {
            values: [fill; LEAF_VOXELS],
            active: LeafMask::EMPTY,
        }
    }
}

/// Size of a constant tile: the child slot of a node it replaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileSpan {
    /// An 8^3-voxel tile in a 16^3 internal node (in place of a leaf).
    Voxels8,
    /// A 128^3-voxel tile in a 32^3 internal node (in place of a 16^3 node).
    Voxels128,
    /// A 4096^3-voxel tile in the root table (in place of a 32^3 node).
    Voxels4096,
}

impl TileSpan {
    /// Voxels along one edge of the tile.
    pub fn dim(self) -> i32 {
        match self {
            TileSpan::Voxels8 => LEAF_DIM,
            TileSpan::Voxels128 => NODE4_DIM,
            TileSpan::Voxels4096 => NODE5_DIM,
        }
    }
}

/// A constant region of a grid, stored as one value in a node instead of voxels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tile<T> {
    /// Size of the region.
    pub span: TileSpan,
    /// Minimum voxel index of the region; each component a multiple of `span.dim()`.
    pub origin: [i32; 3],
    /// The region's value.
    pub value: T,
    /// Whether the region's voxels are active.
    pub active: bool,
}

/// A sparse grid ready to write: named, classed, transformed leaf blocks and tiles.
///
/// Voxels not covered by a leaf or tile read as inactive `background`.
#[derive(Debug, Clone)]
pub struct VdbGrid<T> {
    /// Grid name (`name` metadata), e.g. `"density"`; non-empty, unique within a file.
    pub name: String,
    /// Grid class.
    pub class: GridClass,
    /// `vector_type` metadata; written for vector grids only.
    pub vector_type: Option<VectorType>,
    /// Index-to-world mapping.
    pub transform: VdbTransform,
    /// Value of every voxel not stored (0 for fog volumes, the half band width in metres for
    /// level sets).
    pub background: T,
    /// Leaf blocks keyed by their origin ([`leaf_origin`]).
    pub leaves: HashMap<[i32; 3], LeafBlock<T>>,
    /// Constant tiles; they may not overlap each other or any leaf.
    pub tiles: Vec<Tile<T>>,
}

impl<T: VdbValue> VdbGrid<T> {
    /// An empty grid.
    pub fn new(name: &str, class: GridClass, transform: VdbTransform, background: T) -> Self {
        VdbGrid {
            name: name.to_string(),
            class,
            vector_type: None,
            transform,
            background,
            leaves: HashMap::new(),
            tiles: Vec::new(),
        }
    }

    /// Sets voxel `ijk` to `value` and marks it active (creating its leaf filled with background).
    pub fn set_active(&mut self, ijk: [i32; 3], value: T) {
        let bg = self.background;
        let leaf = self
            .leaves
            .entry(leaf_origin(ijk))
            .or_insert_with(|| LeafBlock::filled(bg));
        let n = leaf_offset(ijk);
        leaf.values[n] = value;
        leaf.active.set_on(n);
    }

    /// Number of active voxels, active tiles counted by their volume.
    pub fn active_voxel_count(&self) -> u64 {
        let leaves: u64 = self
            .leaves
            .values()
            .map(|l| l.active.count_on() as u64)
            .sum();
        let tiles: u64 = self
            .tiles
            .iter()
            .filter(|t| t.active)
            .map(|t| (t.span.dim() as u64).pow(3))
            .sum();
        leaves + tiles
    }

    /// Inclusive index bounding box `(min, max)` of the active voxels and tiles, `None` if none.
    pub fn active_bbox(&self) -> Option<([i32; 3], [i32; 3])> {
        let mut bb: Option<([i32; 3], [i32; 3])> = None;
        let mut grow = |lo: [i32; 3], hi: [i32; 3]| {
            let b = bb.get_or_insert((lo, hi));
            for a in 0..3 {
                b.0[a] = b.0[a].min(lo[a]);
                b.1[a] = b.1[a].max(hi[a]);
            }
        };
        for (o, leaf) in &self.leaves {
            for n in leaf.active.iter_on() {
                let ijk = [
                    o[0] + (n >> 6) as i32,
                    o[1] + ((n >> 3) & 7) as i32,
                    o[2] + (n & 7) as i32,
                ];
                grow(ijk, ijk);
            }
        }
        for t in self.tiles.iter().filter(|t| t.active) {
            grow(t.origin, t.origin.map(|c| c + t.span.dim() - 1));
        }
        bb
    }
}

/// A grid of either supported value type, for [`encode_vdb`] / [`write_vdb`].
#[derive(Debug, Clone, Copy)]
pub enum AnyGrid<'a> {
    /// A `FloatGrid`.
    Float(&'a VdbGrid<f32>),
    /// A `Vec3SGrid`.
    Vec3(&'a VdbGrid<[f32; 3]>),
}

impl AnyGrid<'_> {
    /// The grid's name.
    fn name(&self) -> &str {
        match self {
            AnyGrid::Float(g) => &g.name,
            AnyGrid::Vec3(g) => &g.name,
        }
    }
}

/// Encodes grids as a complete `.vdb` file image.
///
/// Returns an error message for an empty or duplicate grid name, a non-finite or non-positive
/// voxel size, non-finite origin, background or values, a leaf key that is not a leaf origin,
/// or a tile that is misaligned or overlaps a leaf or another tile.
pub fn encode_vdb(
    grids: &[AnyGrid],
    compression: VdbCompression,
) -> std::result::Result<Vec<u8>, String> {
    let mut names = std::collections::HashSet::new();
    for g in grids {
        if g.name().is_empty() {
            return Err("a grid has an empty name".into());
        }
        if !names.insert(g.name()) {
            return Err(format!("two grids are named '{}'", g.name()));
        }
    }
    let mut out = Vec::new();
    out.extend_from_slice(&MAGIC.to_le_bytes());
    put_u32(&mut out, FILE_FORMAT_VERSION);
    put_u32(&mut out, LIBRARY_VERSION.0);
    put_u32(&mut out, LIBRARY_VERSION.1);
    out.push(1); // has grid offsets
    let uuid_at = out.len();
    out.extend_from_slice(&[b'0'; 36]);
    put_u32(&mut out, 0); // file-level metadata: none
    put_u32(&mut out, grids.len() as u32);
    for g in grids {
        match g {
            AnyGrid::Float(g) => write_grid(&mut out, g, compression),
            AnyGrid::Vec3(g) => write_grid(&mut out, g, compression),
        }
        .map_err(|e| format!("grid '{}': {e}", g.name()))?;
    }
    let uuid = content_uuid(&out);
    out[uuid_at..uuid_at + 36].copy_from_slice(uuid.as_bytes());
    Ok(out)
}

/// Writes grids to a `.vdb` file atomically (see [`encode_vdb`] for what is rejected).
pub fn write_vdb(path: &Path, grids: &[AnyGrid], compression: VdbCompression) -> Result<()> {
    let bytes = encode_vdb(grids, compression).map_err(|reason| IoError::InvalidData {
        path: path.to_path_buf(),
        reason,
    })?;
    write_atomic(path, &bytes)
}

/// A version-4-style uuid string hashed from the file bytes (deterministic per content).
fn content_uuid(bytes: &[u8]) -> String {
    let mut h = [0u64; 2];
    for (seed, word) in h.iter_mut().enumerate() {
        let mut s = std::collections::hash_map::DefaultHasher::new();
        seed.hash(&mut s);
        bytes.hash(&mut s);
        *word = s.finish();
    }
    let mut b = [0u8; 16];
    b[..8].copy_from_slice(&h[0].to_le_bytes());
    b[8..].copy_from_slice(&h[1].to_le_bytes());
    b[6] = (b[6] & 0x0f) | 0x40;
    b[8] = (b[8] & 0x3f) | 0x80;
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

fn put_u32(out: &mut Vec<u8>, v: u32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_i32(out: &mut Vec<u8>, v: i32) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_i64(out: &mut Vec<u8>, v: i64) {
    out.extend_from_slice(&v.to_le_bytes());
}

fn put_f64(out: &mut Vec<u8>, v: f64) {
    out.extend_from_slice(&v.to_le_bytes());
}

/// OpenVDB's string encoding: `u32` length, then the bytes.
fn put_str(out: &mut Vec<u8>, s: &str) {
    put_u32(out, s.len() as u32);
    out.extend_from_slice(s.as_bytes());
}

#[cfg(test)]
#[path = "vdb_tests.rs"]
mod tests;
