//! Tests of the preview renderer, its overlays, PNG files, contact sheets and animations.

use super::camera::{Camera, PITCH_DEG, YAW_DEG};
use super::*;
use crate::error::IoError;
use crate::test_util::scratch;
use std::path::PathBuf;

fn settings(dim: usize, w: u32, h: u32) -> PreviewSettings {
    PreviewSettings {
        width: w,
        height: h,
        bounds_min: [0.0, 0.0, 0.0],
        bounds_max: [1.0, 1.0, 1.0],
        dim,
    }
}

/// Renders `positions` in `colours` (no colliders).
fn render(s: &PreviewSettings, positions: &[[f32; 3]], colours: &[[u8; 3]], r: f32) -> Rgb8Image {
    let scene = PreviewScene {
        positions,
        colours,
        bodies: &[],
        colliders: &[],
        radius: r,
    };
    render_preview(s, &scene)
}

fn is_background(c: [u8; 3]) -> bool {
    // Dark, neutral grey from the gradient.
    c.iter().all(|&v| v <= 62) && c[2] >= c[0] && c[2] - c[0] <= 12
}

fn roughly(c: [u8; 3], target: [u8; 3]) -> bool {
    c.iter()
        .zip(target)
        .all(|(&a, b)| (f32::from(a) - f32::from(b)).abs() <= 0.35 * f32::from(b) + 12.0)
}

/// The camera's direction towards the viewer (world).
fn toward() -> [f32; 3] {
    let (y, p) = (YAW_DEG.to_radians(), PITCH_DEG.to_radians());
    [y.sin() * p.cos(), p.sin(), y.cos() * p.cos()]
}

#[test]
fn image_has_requested_size() {
    for dim in [2, 3] {
        let img = render(&settings(dim, 64, 48), &[[0.5; 3]], &[[200; 3]], 0.01);
        assert_eq!((img.width, img.height), (64, 48));
        assert_eq!(img.pixels.len(), 64 * 48 * 3);
    }
    let empty = render(&settings(3, 0, 10), &[[0.5; 3]], &[[200; 3]], 0.01);
    assert_eq!(empty.pixels.len(), 0);
}

#[test]
fn centre_particle_has_its_colour_and_corners_stay_background() {
    let colour = [200, 60, 40];
    for dim in [2, 3] {
        let img = render(&settings(dim, 101, 81), &[[0.5, 0.5, 0.5]], &[colour], 0.08);
        let c = img.pixel(50, 40);
        assert!(roughly(c, colour), "dim {dim}: centre {c:?}");
        for (x, y) in [(0, 0), (100, 0), (0, 80), (100, 80)] {
            let p = img.pixel(x, y);
            assert!(is_background(p), "dim {dim}: corner ({x},{y}) = {p:?}");
        }
    }
}

#[test]
fn two_d_is_y_up() {
    let s = settings(2, 80, 80);
    let img = render(&s, &[[0.5, 0.97, 0.0]], &[[255, 40, 40]], 0.02);
    let red_rows: Vec<u32> = (0..80)
        .filter(|&y| {
            (0..80).any(|x| {
                let p = img.pixel(x, y);
                p[0] > 120 && p[1] < 80
            })
        })
        .collect();
    assert!(!red_rows.is_empty());
    assert!(red_rows.iter().all(|&y| y < 12), "rows {red_rows:?}");
}

#[test]
fn three_d_is_y_up_and_nearer_particle_wins() {
    let s = settings(3, 120, 120);
    // High particle lands in the upper part of the image.
    let img = render(&s, &[[0.5, 0.95, 0.5]], &[[255, 40, 40]], 0.03);
    let red: Vec<u32> = (0..120)
        .filter(|&y| (0..120).any(|x| img.pixel(x, y)[0] > 120 && img.pixel(x, y)[1] < 90))
        .collect();
    assert!(
        !red.is_empty() && red.iter().all(|&y| y < 50),
        "rows {red:?}"
    );
    // Two particles on the camera's line of sight: the one nearer the viewer is visible,
    // whatever the drawing order.
    let t = toward();
    let near = [0.5 + 0.2 * t[0], 0.5 + 0.2 * t[1], 0.5 + 0.2 * t[2]];
    let far = [0.5, 0.5, 0.5];
    let (red, blue) = ([255, 30, 30], [30, 30, 255]);
    for (order, colours) in [([near, far], [red, blue]), ([far, near], [blue, red])] {
        let img = render(&s, &order, &colours, 0.05);
        let c = img.pixel(60, 60);
        assert!(c[0] > c[2], "near (red) particle hidden: {c:?}");
    }
}

/// Points of a ball of radius `r` at `c`, spacing `h`.
fn ball(c: [f32; 3], r: f32, h: f32) -> Vec<[f32; 3]> {
    let n = (r / h) as i32;
    let mut out = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let d = [i as f32 * h, j as f32 * h, k as f32 * h];
                if d.iter().map(|v| v * v).sum::<f32>() <= r * r {
                    out.push([c[0] + d[0], c[1] + d[1], c[2] + d[2]]);
                }
            }
        }
    }
    out
}

/// A shell of points just inside the faces of the box `lo..hi`, spacing `h`.
fn box_shell(lo: [f32; 3], hi: [f32; 3], h: f32) -> Vec<[f32; 3]> {
    let n: [usize; 3] = std::array::from_fn(|a| ((hi[a] - lo[a]) / h) as usize + 1);
    let mut out = Vec::new();
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                let idx = [i, j, k];
                if (0..3).any(|a| idx[a] == 0 || idx[a] + 1 == n[a]) {
                    out.push(std::array::from_fn(|a| lo[a] + idx[a] as f32 * h));
                }
            }
        }
    }
    out
}

/// Mean red and green of the pixels where a red body shows (red well above green).
fn red_body_brightness(img: &Rgb8Image) -> (f32, usize) {
    let (mut sum, mut n) = (0.0, 0);
    for y in 0..img.height {
        for x in 0..img.width {
            let p = img.pixel(x, y);
            if f32::from(p[0]) > 1.6 * f32::from(p[1]) + 20.0 {
                sum += f32::from(p[0]);
                n += 1;
            }
        }
    }
    (sum / n.max(1) as f32, n)
}

/// A body pressed against a wall's face, for a wall on the -x side (its face towards +x, on
/// the screen's left) and one at the back (its face towards +z, the screen's right): the light
/// is placed from the camera and the scene, so the body is lit in both.
#[test]
fn a_body_against_a_wall_is_lit_whichever_side_it_strikes() {
    let s = settings(3, 240, 180);
    let h = 0.02;
    // (axis the wall's face looks along, which is x or z; the other horizontal axis)
    for (normal, across) in [(0, 2), (2, 0)] {
        let (mut lo, mut hi) = ([0.05; 3], [0.95; 3]);
        (lo[normal], hi[normal]) = (0.1, 0.25);
        let wall = box_shell(lo, hi, h);
        let mut centre = [0.0, 0.35, 0.0];
        (centre[normal], centre[across]) = (0.33, 0.5);
        let body = ball(centre, 0.08, h);
        let face = ["+x", "y", "+z"][normal];
        let colours = vec![[230, 70, 60]; body.len()];
        let scene = PreviewScene {
            positions: &body,
            colours: &colours,
            bodies: &[],
            colliders: &wall,
            radius: 0.5 * h,
        };
        let img = render_preview(&s, &scene);
        let (red, n) = red_body_brightness(&img);
        let no_wall = PreviewScene {
            colliders: &[],
            ..scene
        };
        let (free, _) = red_body_brightness(&render_preview(&s, &no_wall));
        assert!(n > 100, "face {face}: body hardly visible ({n} pixels)");
        // In the wall's shadow only the ambient part of the light (about half) is left.
        assert!(
            red > 0.85 * free && red > 120.0,
            "face {face}: body in shadow, mean red {red} (without the wall {free})"
        );
        // The struck face itself is lit, above the body: brighter than the ambient part of
        // the light alone (about 0.3) would make the collider grey.
        let mut above = [0.0; 3];
        (above[normal], above[1], above[across]) = (0.25, 0.75, 0.5);
        let cam = Camera::view(false, [0.0; 3], [1.0; 3], 240.0, 180.0);
        let (px, py, _) = cam.project(above);
        let mean: f32 = (-1..=1)
            .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
            .map(|(dx, dy)| {
                let p = img.pixel((px as i32 + dx) as u32, (py as i32 + dy) as u32);
                p.iter().map(|&c| f32::from(c)).sum::<f32>() / 3.0
            })
            .sum::<f32>()
            / 9.0;
        let grey = COLLIDER_COLOUR.iter().map(|&c| f32::from(c)).sum::<f32>() / 3.0;
        assert!(
            mean > 0.55 * grey,
            "face {face}: the wall's face is dark ({mean})"
        );
    }
}

/// Two pieces of one colour, one in front of the other: the front piece's silhouette is
/// darkened where it passes over the back piece, so the pieces read as two.
#[test]
fn a_piece_in_front_of_another_of_the_same_colour_is_outlined() {
    let s = settings(3, 160, 160);
    let t = toward();
    let r = 0.06;
    // The front sphere is nearer the viewer and a little to the screen's right (camera
    // right is (cos yaw, 0, -sin yaw)).
    let right = [YAW_DEG.to_radians().cos(), 0.0, -YAW_DEG.to_radians().sin()];
    let back = [0.5 - 0.25 * t[0], 0.5 - 0.25 * t[1], 0.5 - 0.25 * t[2]];
    let front: [f32; 3] = std::array::from_fn(|a| 0.5 + 0.25 * t[a] + 0.05 * right[a]);
    let white = [[235, 235, 235]; 2];
    let img = render(&s, &[back, front], &white, r);
    let alone = render(&s, &[back], &white[..1], r);
    // The front sphere covers the back one's centre; somewhere on the row through the
    // centre, within the back sphere's disc, a pixel is much darker than the back sphere.
    let cy = 80;
    let darkest_over_back = (40..120)
        .filter(|&x| alone.pixel(x, cy)[0] > 120)
        .map(|x| img.pixel(x, cy)[0])
        .min()
        .unwrap();
    let back_there = (40..120).map(|x| alone.pixel(x, cy)[0]).max().unwrap();
    assert!(
        f32::from(darkest_over_back) < 0.6 * f32::from(back_there),
        "no outline: darkest {darkest_over_back}, back sphere {back_there}"
    );
}

#[test]
fn render_is_deterministic_and_tolerates_bad_input() {
    let pts: Vec<[f32; 3]> = (0..500)
        .map(|i| {
            let t = i as f32 * 0.37;
            [
                0.5 + 0.3 * t.sin(),
                0.2 + 0.001 * i as f32,
                0.5 + 0.3 * t.cos(),
            ]
        })
        .chain([[f32::NAN, 0.0, 0.0], [1e30, -1e30, 0.0]])
        .collect();
    let s = settings(3, 64, 64);
    let a = render(&s, &pts, &[[10, 200, 30]], 0.02);
    let b = render(&s, &pts, &[[10, 200, 30]], 0.02);
    assert_eq!(a, b);
    let weird = PreviewSettings {
        bounds_min: [1.0, f32::NAN, 2.0],
        bounds_max: [1.0, 0.0, -2.0],
        ..s
    };
    let _ = render(&weird, &pts, &[], f32::INFINITY);
}

#[test]
fn a_colour_scale_maps_its_range_onto_the_colour_map_ends() {
    let values = [3.0, 2.0, f32::NAN, 5.0, 4.5];
    let scale = ColourScale::fit("speed", "m/s", &values);
    assert_eq!((scale.min, scale.max), (2.0, 5.0));
    assert_eq!(scale.colour(2.0), viridis(0.0));
    assert_eq!(scale.colour(5.0), viridis(1.0));
    assert_eq!(scale.colour(9.0), viridis(1.0));
    assert_ne!(scale.colour(3.5), viridis(0.0));
    assert_ne!(viridis(0.0), viridis(1.0));
    // Viridis is dark at its low end and bright at its high end.
    let lum = |c: [u8; 3]| c.iter().map(|&v| u32::from(v)).sum::<u32>();
    assert!(lum(viridis(0.0)) < lum(viridis(0.5)) && lum(viridis(0.5)) < lum(viridis(1.0)));
    // Rendered: a particle at the minimum and one at the maximum take the two ends' hues.
    // The unit square fills 88% of the 60-pixel height, centred: x = 0.2 and 0.8 fall on
    // columns 60 -+ 0.3 * 52.8.
    let s = settings(2, 120, 60);
    let pts = [[0.2, 0.5, 0.0], [0.8, 0.5, 0.0]];
    let img = render(&s, &pts, &[scale.colour(2.0), scale.colour(5.0)], 0.1);
    let (a, b) = (img.pixel(44, 30), img.pixel(76, 30));
    assert!(roughly(a, viridis(0.0)), "{a:?}");
    assert!(roughly(b, viridis(1.0)), "{b:?}");
}

#[test]
fn the_legend_shows_the_colour_bar_from_the_dark_end_to_the_bright_end() {
    let scale = ColourScale::fit("J", "", &[0.8, 1.2]);
    let blank = Rgb8Image::new(320, 240, [0; 3]);
    let mut img = blank.clone();
    scale.draw_legend(&mut img);
    let find = |c: [u8; 3]| {
        (0..img.height)
            .flat_map(|y| (0..img.width).map(move |x| (x, y)))
            .filter(|&(x, y)| img.pixel(x, y) == c)
            .collect::<Vec<_>>()
    };
    let (dark, bright) = (find(viridis(0.0)), find(viridis(1.0)));
    assert!(!dark.is_empty() && !bright.is_empty());
    assert!(dark.iter().all(|d| bright.iter().all(|b| d.0 < b.0)));
    // In the bottom-right quarter, away from the top-left stamp.
    assert!(dark.iter().chain(&bright).all(|&(x, y)| x > 80 && y > 120));
    let differs =
        |x0, x1, y0, y1| (y0..y1).any(|y| (x0..x1).any(|x| img.pixel(x, y) != blank.pixel(x, y)));
    assert!(!differs(0, 320, 0, 120), "legend outside its corner");
}

#[test]
fn the_frame_stamp_is_drawn_top_left_and_recorded_in_the_png() {
    let s = settings(3, 320, 240);
    let plain = render(&s, &[[0.5; 3]], &[[200; 3]], 0.05);
    let stamp = FrameStamp {
        frame: 12,
        time: Some(0.25),
    };
    assert_eq!(stamp.label(), "frame 12  t = 0.250 s");
    let mut img = plain.clone();
    stamp.draw(&mut img);
    let changed: Vec<(u32, u32)> = (0..img.height)
        .flat_map(|y| (0..img.width).map(move |x| (x, y)))
        .filter(|&(x, y)| img.pixel(x, y) != plain.pixel(x, y))
        .collect();
    assert!(changed.len() > 100, "{} pixels changed", changed.len());
    assert!(
        changed.iter().all(|&(x, y)| x < 200 && y < 20),
        "stamp outside its corner"
    );
    // Another frame number draws other pixels.
    let mut other = plain.clone();
    FrameStamp { frame: 13, ..stamp }.draw(&mut other);
    assert_ne!(other, img);

    let dir = scratch("stamp");
    let path = dir.path().join("preview_0012.png");
    write_png_with_text(&path, &img, &stamp.to_png_text()).unwrap();
    let (back, text) = read_png_with_text(&path).unwrap();
    assert_eq!(back, img);
    assert_eq!(FrameStamp::from_png_text(&text), Some(stamp));
    write_png(&path, &img).unwrap();
    let (_, none) = read_png_with_text(&path).unwrap();
    assert_eq!(FrameStamp::from_png_text(&none), None);
}

#[test]
fn png_has_signature_and_round_trips() {
    let img = render(&settings(3, 32, 24), &[[0.5; 3]], &[[200; 3]], 0.1);
    let bytes = encode_png(&img).unwrap();
    assert_eq!(
        &bytes[..8],
        &[0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a]
    );
    let dec = png::Decoder::new(std::io::Cursor::new(&bytes));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (32, 24));
    assert_eq!(&buf[..info.buffer_size()], &img.pixels[..]);

    let dir = scratch("png");
    let path = dir.path().join("preview.png");
    write_png(&path, &img).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    assert_eq!(read_png(&path).unwrap(), img);
    let missing = read_png(&dir.path().join("nope.png")).unwrap_err();
    assert!(missing.to_string().contains("nope.png"), "{missing}");
}

#[test]
fn shrinking_averages_boxes() {
    let mut img = Rgb8Image::new(4, 2, [0; 3]);
    for x in 0..2 {
        for y in 0..2 {
            let i = (y * 4 + x) * 3;
            img.pixels[i..i + 3].copy_from_slice(&[200, 100, 40]);
        }
    }
    let s = img.shrunk_to(2);
    assert_eq!((s.width, s.height), (2, 1));
    assert_eq!(s.pixel(0, 0), [200, 100, 40]);
    assert_eq!(s.pixel(1, 0), [0, 0, 0]);
    assert_eq!(img.shrunk_to(8), img);
}

#[test]
fn png_errors_name_the_path() {
    let bad = Rgb8Image {
        width: 4,
        height: 4,
        pixels: vec![0; 5],
    };
    assert!(
        encode_png(&bad)
            .unwrap_err()
            .to_string()
            .contains("<in-memory>")
    );
    let dir = scratch("png-bad");
    let path = dir.path().join("bad.png");
    let err = write_png(&path, &bad).unwrap_err();
    assert!(matches!(err, IoError::Png { .. }));
    assert!(err.to_string().contains("bad.png"), "{err}");
    assert!(!path.exists());
}

#[test]
fn contact_sheet_tiles_frames() {
    let a = Rgb8Image::new(3, 2, [10, 0, 0]);
    let b = Rgb8Image::new(3, 2, [20, 0, 0]);
    let c = Rgb8Image::new(2, 1, [30, 0, 0]);
    let sheet = contact_sheet(&[a, b, c], 2);
    assert_eq!((sheet.width, sheet.height), (6, 4));
    assert_eq!(sheet.pixels.len(), 6 * 4 * 3);
    assert_eq!(sheet.pixel(0, 0), [10, 0, 0]);
    assert_eq!(sheet.pixel(2, 1), [10, 0, 0]);
    assert_eq!(sheet.pixel(3, 0), [20, 0, 0]);
    assert_eq!(sheet.pixel(5, 1), [20, 0, 0]);
    assert_eq!(sheet.pixel(0, 2), [30, 0, 0]);
    assert_eq!(sheet.pixel(1, 2), [30, 0, 0]);
    assert_eq!(sheet.pixel(2, 2), [0, 0, 0]);
    assert_eq!(sheet.pixel(0, 3), [0, 0, 0]);
    assert_eq!(sheet.pixel(4, 3), [0, 0, 0]);
    // Columns are clamped to 1..=n.
    let one = Rgb8Image::new(2, 2, [1, 2, 3]);
    let row = contact_sheet(&[one.clone(), one.clone()], 10);
    assert_eq!((row.width, row.height), (4, 2));
    let col = contact_sheet(&[one.clone(), one], 0);
    assert_eq!((col.width, col.height), (2, 4));
    assert_eq!(contact_sheet(&[], 3).pixels.len(), 0);
}

/// Decodes an APNG: its frame count from `acTL`, and every frame's pixels.
fn decode_animation(bytes: &[u8]) -> (u32, Vec<Rgb8Image>) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let declared = reader.info().animation_control.unwrap().num_frames;
    let mut frames = Vec::new();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    while let Ok(info) = reader.next_frame(&mut buf) {
        frames.push(Rgb8Image {
            width: info.width,
            height: info.height,
            pixels: buf[..info.buffer_size()].to_vec(),
        });
    }
    (declared, frames)
}

#[test]
fn an_animation_decodes_to_its_frames_in_order() {
    let frames: Vec<Rgb8Image> = (0..4u8)
        .map(|k| Rgb8Image::new(6, 4, [40 * k, 200 - 30 * k, 7]))
        .collect();
    let name = |k: usize| PathBuf::from(format!("f{k}.png"));
    let bytes = encode_animation(4, 12, |k| Ok((name(k), frames[k].clone()))).unwrap();
    let (declared, decoded) = decode_animation(&bytes);
    assert_eq!(declared, 4);
    assert_eq!(decoded, frames);

    let odd = Rgb8Image::new(5, 4, [0; 3]);
    let err = encode_animation(3, 12, |k| {
        Ok((
            name(k),
            if k == 2 {
                odd.clone()
            } else {
                frames[k].clone()
            },
        ))
    })
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("f2.png") && err.contains("5x4") && err.contains("6x4"),
        "{err}"
    );
    assert!(encode_animation(0, 12, |k| Ok((name(k), frames[0].clone()))).is_err());
}
