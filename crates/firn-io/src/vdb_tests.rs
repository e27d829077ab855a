use super::*;

fn unit() -> VdbTransform {
    VdbTransform {
        voxel_size: 1.0,
        origin: [0.0; 3],
    }
}

#[test]
fn leaf_offset_is_x_major_and_handles_negatives() {
    assert_eq!(leaf_offset([0, 0, 0]), 0);
    assert_eq!(leaf_offset([0, 0, 1]), 1);
    assert_eq!(leaf_offset([0, 1, 0]), 8);
    assert_eq!(leaf_offset([1, 0, 0]), 64);
    assert_eq!(leaf_offset([7, 7, 7]), 511);
    // -1 is the last voxel of the leaf starting at -8.
    assert_eq!(leaf_origin([-1, -8, -9]), [-8, -8, -16]);
    assert_eq!(leaf_offset([-1, -1, -1]), 511);
}

#[test]
fn internal_slots_and_root_keys() {
    assert_eq!(node4_slot([8, 0, 0]), 256);
    assert_eq!(node4_slot([0, 8, 0]), 16);
    assert_eq!(node4_slot([0, 0, 127]), 15);
    assert_eq!(node5_slot([128, 0, 0]), 1024);
    assert_eq!(node5_slot([0, 0, 4095]), 31);
    assert_eq!(root_key([-1, 4096, 5000]), [-4096, 4096, 4096]);
    assert_eq!(node5_slot([-1, -1, -1]), 32 * 32 * 32 - 1);
}

#[test]
fn node_mask_bits_and_iteration() {
    let mut m = LeafMask::EMPTY;
    for n in [0, 63, 64, 300, 511] {
        m.set_on(n);
    }
    assert_eq!(m.count_on(), 5);
    assert!(m.is_on(64) && !m.is_on(65));
    assert_eq!(m.0[1], 1);
    assert_eq!(m.iter_on().collect::<Vec<_>>(), vec![0, 63, 64, 300, 511]);
    m.set_off(63);
    assert_eq!(m.0[0], 1);
}

#[test]
fn inactive_value_classification_matches_openvdb_codes() {
    let bg = 3.0_f32;
    let active = LeafMask::EMPTY;
    let child = LeafMask::EMPTY;
    let mut v = [bg; 512];
    assert_eq!(classify_inactive(&v, &active, &child, bg).0, 0);
    v[5] = -bg;
    assert_eq!(
        classify_inactive(&v, &active, &child, bg),
        (mask_code::MASK_AND_NO_INACTIVE_VALS, [-bg, bg])
    );
    let all_minus = [-bg; 512];
    assert_eq!(classify_inactive(&all_minus, &active, &child, bg).0, 1);
    v[6] = 1.0;
    assert_eq!(classify_inactive(&v, &active, &child, bg).0, 6);
    let mut two = [1.0; 512];
    two[0] = 2.0;
    assert_eq!(
        classify_inactive(&two, &active, &child, bg),
        (mask_code::MASK_AND_TWO_INACTIVE_VALS, [2.0, 1.0])
    );
    let mut one = [bg; 512];
    one[9] = 7.0;
    assert_eq!(
        classify_inactive(&one, &active, &child, bg),
        (mask_code::MASK_AND_ONE_INACTIVE_VAL, [7.0, bg])
    );
    // Active voxels and child slots do not count as inactive values.
    let mut a = LeafMask::EMPTY;
    a.set_on(6);
    let mut c = LeafMask::EMPTY;
    c.set_on(5);
    assert_eq!(classify_inactive(&v, &a, &c, bg).0, 0);
}

#[test]
fn header_and_offsets_are_consistent() {
    let mut g = VdbGrid::new("d", GridClass::FogVolume, unit(), 0.0_f32);
    g.set_active([1, 2, 3], 4.0);
    g.set_active([-5000, 0, 9000], 2.0);
    let bytes = encode_vdb(&[AnyGrid::Float(&g)], VdbCompression::Zip).unwrap();
    assert_eq!(&bytes[0..8], &MAGIC.to_le_bytes());
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 224);
    let uuid = std::str::from_utf8(&bytes[21..57]).unwrap();
    assert_eq!(uuid.len(), 36);
    assert_eq!(uuid.as_bytes()[14], b'4');
    // Grid descriptor after the empty file metadata and grid count.
    let mut at = 57 + 4 + 4;
    let read_str = |at: &mut usize| {
        let n = u32::from_le_bytes(bytes[*at..*at + 4].try_into().unwrap()) as usize;
        let s = std::str::from_utf8(&bytes[*at + 4..*at + 4 + n])
            .unwrap()
            .to_string();
        *at += 4 + n;
        s
    };
    assert_eq!(read_str(&mut at), "d");
    assert_eq!(read_str(&mut at), "Tree_float_5_4_3");
    assert_eq!(read_str(&mut at), "");
    let off = |i: usize| i64::from_le_bytes(bytes[at + 8 * i..at + 8 * i + 8].try_into().unwrap());
    assert_eq!(off(0) as usize, at + 24);
    assert!(off(1) > off(0));
    assert_eq!(off(2) as usize, bytes.len());
    // Content-derived uuid: identical grids give identical files.
    let again = encode_vdb(&[AnyGrid::Float(&g)], VdbCompression::Zip).unwrap();
    assert_eq!(bytes, again);
}

#[test]
fn bbox_and_count_include_active_tiles() {
    let mut g = VdbGrid::new("d", GridClass::FogVolume, unit(), 0.0_f32);
    g.set_active([-3, 4, 5], 1.0);
    g.tiles.push(Tile {
        span: TileSpan::Voxels8,
        origin: [16, 0, 0],
        value: 2.0,
        active: true,
    });
    assert_eq!(g.active_voxel_count(), 513);
    assert_eq!(g.active_bbox(), Some(([-3, 0, 0], [23, 7, 7])));
}

#[test]
fn bad_grids_are_rejected_with_reasons() {
    let mut g = VdbGrid::new("d", GridClass::FogVolume, unit(), 0.0_f32);
    g.set_active([0, 0, 0], 1.0);
    g.tiles.push(Tile {
        span: TileSpan::Voxels8,
        origin: [0, 0, 0],
        value: 2.0,
        active: true,
    });
    let e = encode_vdb(&[AnyGrid::Float(&g)], VdbCompression::None).unwrap_err();
    assert!(e.contains("overlaps"), "{e}");
    g.tiles.clear();
    g.transform.voxel_size = 0.0;
    let e = encode_vdb(&[AnyGrid::Float(&g)], VdbCompression::None).unwrap_err();
    assert!(e.contains("voxel size"), "{e}");
    g.transform.voxel_size = 1.0;
    g.set_active([1, 0, 0], f32::NAN);
    let e = encode_vdb(&[AnyGrid::Float(&g)], VdbCompression::None).unwrap_err();
    assert!(e.contains("non-finite"), "{e}");
    let h = VdbGrid::new("d", GridClass::FogVolume, unit(), 0.0_f32);
    let e = encode_vdb(
        &[AnyGrid::Float(&h), AnyGrid::Float(&h)],
        VdbCompression::None,
    )
    .unwrap_err();
    assert!(e.contains("two grids"), "{e}");
}

#[test]
fn zip_chunk_falls_back_to_raw_for_incompressible_data() {
    let mut out = Vec::new();
    zip_chunk(&mut out, &[1, 2, 3]).unwrap();
    assert_eq!(i64::from_le_bytes(out[..8].try_into().unwrap()), -3);
    assert_eq!(&out[8..], &[1, 2, 3]);
    let mut out = Vec::new();
    zip_chunk(&mut out, &[0u8; 4096]).unwrap();
    let n = i64::from_le_bytes(out[..8].try_into().unwrap());
    assert!(n > 0 && (n as usize) == out.len() - 8);
}
