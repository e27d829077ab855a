//! The writing half of [`super`]: a grid's leaves and tiles arranged into the 5-4-3 tree and
//! checked ([`build_tree`]), then its descriptor, metadata, transform, topology and value
//! buffers ([`write_grid`]), with OpenVDB's mask compression and optional zlib.

use std::collections::BTreeMap;
use std::io::Write as _;

use super::{
    LeafBlock, LeafMask, NodeMask, TileSpan, VdbCompression, VdbGrid, VdbValue, VectorType,
    leaf_origin, mask_code, node4_slot, node5_slot, put_f64, put_i32, put_i64, put_str, put_u32,
    root_key,
};

/// A metadata value as `MetaMap::writeMeta` stores it.
enum Meta {
    Str(String),
    Vec3i([i32; 3]),
    Int64(i64),
}

/// Writes a metadata map: count, then per entry name, type name, byte size and value.
fn put_meta(out: &mut Vec<u8>, meta: &BTreeMap<&str, Meta>) {
    put_u32(out, meta.len() as u32);
    for (name, value) in meta {
        put_str(out, name);
        match value {
            Meta::Str(s) => {
                put_str(out, "string");
                put_str(out, s);
            }
            Meta::Vec3i(v) => {
                put_str(out, "vec3i");
                put_u32(out, 12);
                v.iter().for_each(|&c| put_i32(out, c));
            }
            Meta::Int64(v) => {
                put_str(out, "int64");
                put_u32(out, 8);
                put_i64(out, *v);
            }
        }
    }
}

/// A 16^3 internal node being assembled: leaf children by slot, tiles by slot.
struct Node4<'a, T> {
    leaves: BTreeMap<usize, &'a LeafBlock<T>>,
    tiles: BTreeMap<usize, (T, bool)>,
}

impl<T> Default for Node4<'_, T> {
    fn default() -> Self {
        Node4 {
            leaves: BTreeMap::new(),
            tiles: BTreeMap::new(),
        }
    }
}

/// A 32^3 internal node being assembled.
struct Node5<'a, T> {
    children: BTreeMap<usize, Node4<'a, T>>,
    tiles: BTreeMap<usize, (T, bool)>,
}

impl<T> Default for Node5<'_, T> {
    fn default() -> Self {
        Node5 {
            children: BTreeMap::new(),
            tiles: BTreeMap::new(),
        }
    }
}

/// A root table entry.
enum RootEntry<'a, T> {
    Tile(T, bool),
    Child(Node5<'a, T>),
}

/// Checks a grid and arranges its leaves and tiles into the 5-4-3 hierarchy.
fn build_tree<T: VdbValue>(
    g: &VdbGrid<T>,
) -> std::result::Result<BTreeMap<[i32; 3], RootEntry<'_, T>>, String> {
    let vs = g.transform.voxel_size;
    if !(vs.is_finite() && vs > 0.0) {
        return Err(format!("voxel size {vs} must be finite and > 0"));
    }
    if !g.transform.origin.iter().all(|c| c.is_finite()) {
        return Err(format!("origin {:?} is not finite", g.transform.origin));
    }
    if !g.background.is_finite() {
        return Err(format!("background {:?} is not finite", g.background));
    }
    let mut root: BTreeMap<[i32; 3], RootEntry<T>> = BTreeMap::new();
    for (&o, leaf) in &g.leaves {
        if leaf_origin(o) != o {
            return Err(format!("leaf key {o:?} is not a multiple of 8"));
        }
        if let Some(v) = leaf.values.iter().find(|v| !v.is_finite()) {
            return Err(format!("leaf {o:?} holds a non-finite value {v:?}"));
        }
        let entry = root
            .entry(root_key(o))
            .or_insert_with(|| RootEntry::Child(Node5::default()));
        let RootEntry::Child(n5) = entry else {
            unreachable!("only children are inserted before tiles");
        };
        n5.children
            .entry(node5_slot(o))
            .or_default()
            .leaves
            .insert(node4_slot(o), leaf);
    }
    for t in &g.tiles {
        let d = t.span.dim();
        if t.origin.iter().any(|c| c & (d - 1) != 0) {
            return Err(format!(
                "tile at {:?} is not aligned to its {d}-voxel span",
                t.origin
            ));
        }
        if !t.value.is_finite() {
            return Err(format!(
                "tile at {:?} has a non-finite value {:?}",
                t.origin, t.value
            ));
        }
        let clash = || format!("tile at {:?} overlaps another tile or a leaf", t.origin);
        let key = root_key(t.origin);
        if t.span == TileSpan::Voxels4096 {
            if root.contains_key(&key) {
                return Err(clash());
            }
            root.insert(key, RootEntry::Tile(t.value, t.active));
            continue;
        }
        let entry = root
            .entry(key)
            .or_insert_with(|| RootEntry::Child(Node5::default()));
        let RootEntry::Child(n5) = entry else {
            return Err(clash());
        };
        let s5 = node5_slot(t.origin);
        if t.span == TileSpan::Voxels128 {
            if n5.children.contains_key(&s5) || n5.tiles.contains_key(&s5) {
                return Err(clash());
            }
            n5.tiles.insert(s5, (t.value, t.active));
        } else {
            if n5.tiles.contains_key(&s5) {
                return Err(clash());
            }
            let n4 = n5.children.entry(s5).or_default();
            let s4 = node4_slot(t.origin);
            if n4.leaves.contains_key(&s4) || n4.tiles.contains_key(&s4) {
                return Err(clash());
            }
            n4.tiles.insert(s4, (t.value, t.active));
        }
    }
    Ok(root)
}

/// Writes one grid (descriptor, offsets, flags, metadata, transform, topology, buffers).
pub(super) fn write_grid<T: VdbValue>(
    out: &mut Vec<u8>,
    g: &VdbGrid<T>,
    compression: VdbCompression,
) -> std::result::Result<(), String> {
    let root = build_tree(g)?;
    put_str(out, &g.name);
    put_str(out, T::TREE_TYPE);
    put_str(out, ""); // no instance parent
    let offsets_at = out.len();
    out.extend_from_slice(&[0u8; 24]);
    let grid_pos = out.len();
    put_u32(out, compression.flags());

    let mut meta = BTreeMap::new();
    meta.insert("class", Meta::Str(g.class.as_str().into()));
    meta.insert("creator", Meta::Str("firn".into()));
    // An empty grid reports OpenVDB's empty CoordBBox: min = i32::MAX, max = i32::MIN.
    let (lo, hi) = g.active_bbox().unwrap_or(([i32::MAX; 3], [i32::MIN; 3]));
    meta.insert("file_bbox_min", Meta::Vec3i(lo));
    meta.insert("file_bbox_max", Meta::Vec3i(hi));
    meta.insert(
        "file_compression",
        Meta::Str(compression.description().into()),
    );
    meta.insert(
        "file_voxel_count",
        Meta::Int64(g.active_voxel_count() as i64),
    );
    meta.insert("name", Meta::Str(g.name.clone()));
    if T::TREE_TYPE == <[f32; 3]>::TREE_TYPE {
        let vt = g.vector_type.unwrap_or(VectorType::Invariant);
        meta.insert("vector_type", Meta::Str(vt.as_str().into()));
    }
    put_meta(out, &meta);

    // Transform: UniformScaleTranslateMap (math/Maps.h ScaleTranslateMap::write).
    let s = g.transform.voxel_size;
    put_str(out, "UniformScaleTranslateMap");
    let vec3 = |out: &mut Vec<u8>, v: [f64; 3]| v.iter().for_each(|&c| put_f64(out, c));
    vec3(out, g.transform.origin);
    vec3(out, [s; 3]); // scale
    vec3(out, [s; 3]); // voxel size
    vec3(out, [1.0 / s; 3]);
    vec3(out, [1.0 / (s * s); 3]);
    vec3(out, [0.5 / s; 3]);

    let mut w = NodeWriter {
        out: &mut *out,
        bg: g.background,
        compression,
    };
    // Topology: buffer count, then the root node.
    put_i32(w.out, 1);
    g.background.put(w.out);
    let n_tiles = root
        .values()
        .filter(|e| matches!(e, RootEntry::Tile(..)))
        .count();
    put_u32(w.out, n_tiles as u32);
    put_u32(w.out, (root.len() - n_tiles) as u32);
    for (key, e) in &root {
        if let RootEntry::Tile(v, active) = e {
            key.iter().for_each(|&c| put_i32(w.out, c));
            v.put(w.out);
            w.out.push(u8::from(*active));
        }
    }
    for (key, e) in &root {
        if let RootEntry::Child(n5) = e {
            key.iter().for_each(|&c| put_i32(w.out, c));
            w.node5_topology(n5)?;
        }
    }
    let block_pos = w.out.len();
    for e in root.values() {
        if let RootEntry::Child(n5) = e {
            for n4 in n5.children.values() {
                for leaf in n4.leaves.values() {
                    leaf.active.put(w.out);
                    w.values(&leaf.values, &leaf.active, &LeafMask::EMPTY)?;
                }
            }
        }
    }
    let end_pos = out.len();
    for (i, p) in [grid_pos, block_pos, end_pos].into_iter().enumerate() {
        let at = offsets_at + 8 * i;
        out[at..at + 8].copy_from_slice(&(p as i64).to_le_bytes());
    }
    Ok(())
}

/// Streams node records of one grid with its background and compression.
struct NodeWriter<'o, T> {
    out: &'o mut Vec<u8>,
    bg: T,
    compression: VdbCompression,
}

impl<T: VdbValue> NodeWriter<'_, T> {
    /// Topology of a 32^3 node: child mask, value mask, tile values, then its children.
    fn node5_topology(&mut self, n: &Node5<T>) -> std::result::Result<(), String> {
        self.node_header::<512>(n.children.keys().copied(), &n.tiles)?;
        for n4 in n.children.values() {
            self.node4_topology(n4)?;
        }
        Ok(())
    }

    /// Topology of a 16^3 node: child mask, value mask, tile values, then its leaves' masks.
    fn node4_topology(&mut self, n: &Node4<T>) -> std::result::Result<(), String> {
        self.node_header::<64>(n.leaves.keys().copied(), &n.tiles)?;
        for leaf in n.leaves.values() {
            leaf.active.put(self.out);
        }
        Ok(())
    }

    /// An internal node's header: child mask, value mask and its tile values (children's slots
    /// hold zero, empty slots the background), for a node of `W * 64` slots.
    fn node_header<const W: usize>(
        &mut self,
        children: impl Iterator<Item = usize>,
        tiles: &BTreeMap<usize, (T, bool)>,
    ) -> std::result::Result<(), String> {
        let mut child = NodeMask::<W>::EMPTY;
        let mut active = NodeMask::<W>::EMPTY;
        let mut values = vec![self.bg; W * 64];
        for s in children {
            child.set_on(s);
            values[s] = T::ZERO;
        }
        for (&s, &(v, a)) in tiles {
            values[s] = v;
            if a {
                active.set_on(s);
            }
        }
        child.put(self.out);
        active.put(self.out);
        self.values(&values, &active, &child)
    }

    /// A node's value array as `io::writeCompressedValues` stores it: the mask-compression
    /// code, its inactive values and selection mask, then the (optionally zipped) values.
    fn values<const W: usize>(
        &mut self,
        values: &[T],
        active: &NodeMask<W>,
        child: &NodeMask<W>,
    ) -> std::result::Result<(), String> {
        let mut payload = Vec::with_capacity(std::mem::size_of_val(values));
        if self.compression == VdbCompression::None {
            self.out.push(mask_code::NO_MASK_AND_ALL_VALS);
            values.iter().for_each(|v| v.put(&mut payload));
        } else {
            let (code, inactive) = classify_inactive(values, active, child, self.bg);
            self.out.push(code);
            use mask_code::*;
            if matches!(
                code,
                NO_MASK_AND_ONE_INACTIVE_VAL | MASK_AND_ONE_INACTIVE_VAL
            ) {
                inactive[0].put(self.out);
            }
            if code == MASK_AND_TWO_INACTIVE_VALS {
                inactive[0].put(self.out);
                inactive[1].put(self.out);
            }
            if code == NO_MASK_AND_ALL_VALS {
                values.iter().for_each(|v| v.put(&mut payload));
            } else {
                if matches!(
                    code,
                    MASK_AND_NO_INACTIVE_VALS
                        | MASK_AND_ONE_INACTIVE_VAL
                        | MASK_AND_TWO_INACTIVE_VALS
                ) {
                    // Selection bit on = inactive value 1, off = inactive value 0.
                    let mut select = NodeMask::<W>::EMPTY;
                    for (n, v) in values.iter().enumerate() {
                        if !active.is_on(n) && *v == inactive[1] {
                            select.set_on(n);
                        }
                    }
                    select.put(self.out);
                }
                active.iter_on().for_each(|n| values[n].put(&mut payload));
            }
        }
        if self.compression == VdbCompression::Zip {
            zip_chunk(self.out, &payload)
        } else {
            self.out.extend_from_slice(&payload);
            Ok(())
        }
    }
}

/// Chooses the mask-compression code for a node's inactive values (`MaskCompress` in
/// io/Compression.h) and returns it with inactive values 0 and 1 as the reader will rebuild them.
pub(super) fn classify_inactive<T: VdbValue, const W: usize>(
    values: &[T],
    active: &NodeMask<W>,
    child: &NodeMask<W>,
    bg: T,
) -> (u8, [T; 2]) {
    use mask_code::*;
    let mut found: Vec<T> = Vec::with_capacity(3);
    for (n, v) in values.iter().enumerate() {
        if active.is_on(n) || child.is_on(n) || found.contains(v) {
            continue;
        }
        found.push(*v);
        if found.len() > 2 {
            return (NO_MASK_AND_ALL_VALS, [bg, bg]);
        }
    }
    let minus = bg.negate();
    match found.as_slice() {
        [] => (NO_MASK_OR_INACTIVE_VALS, [bg, bg]),
        [a] if *a == bg => (NO_MASK_OR_INACTIVE_VALS, [bg, bg]),
        [a] if *a == minus => (NO_MASK_AND_MINUS_BG, [minus, bg]),
        [a] => (NO_MASK_AND_ONE_INACTIVE_VAL, [*a, bg]),
        [a, b] => {
            let (a, b) = (*a, *b);
            if a != bg && b != bg {
                (MASK_AND_TWO_INACTIVE_VALS, [a, b])
            } else {
                let other = if a == bg { b } else { a };
                if other == minus {
                    (MASK_AND_NO_INACTIVE_VALS, [minus, bg])
                } else {
                    (MASK_AND_ONE_INACTIVE_VAL, [other, bg])
                }
            }
        }
        _ => unreachable!("at most two distinct values are collected"),
    }
}

/// zlib-compresses a chunk (`io::zipToStream`): `i64` compressed length and the zlib stream, or
/// the negated raw length and the raw bytes when compression does not make it smaller.
pub(super) fn zip_chunk(out: &mut Vec<u8>, raw: &[u8]) -> std::result::Result<(), String> {
    let mut enc = flate2::write::ZlibEncoder::new(
        Vec::with_capacity(raw.len() / 2),
        flate2::Compression::default(),
    );
    let zipped = enc
        .write_all(raw)
        .and_then(|()| enc.finish())
        .map_err(|e| format!("zlib compression failed: {e}"))?;
    if zipped.len() < raw.len() {
        put_i64(out, zipped.len() as i64);
        out.extend_from_slice(&zipped);
    } else {
        put_i64(out, -(raw.len() as i64));
        out.extend_from_slice(raw);
    }
    Ok(())
}
