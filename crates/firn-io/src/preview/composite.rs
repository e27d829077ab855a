//! Joining the canvases of parts of a scene rendered apart (one part per rank of a
//! distributed run) into the canvas of the whole scene, pixel by pixel, without the parts'
//! particles.
//!
//! Splats are z-tested overwrites: a pixel ends as the fragment of greatest depth, of the
//! earliest drawn among equal depths, and the floor is drawn first. The particles of the whole
//! scene come in file order, body by body and within a body part by part; so a part sends
//! the pixels its particles cover (each with the depth, colour and body of its fragment) and
//! the receiving canvas, which holds the first part and the floor, takes a later part's
//! fragment where it is nearer the viewer, or as near and of an earlier body.

use super::shade::Canvas;
use crate::error::{IoError, Result};

/// Bytes of one fragment: pixel index (u64), depth (f32), colour (3 f32), body (u32).
const FRAGMENT_BYTES: usize = 8 + 4 + 12 + 4;

impl Canvas {
    /// The pixels this canvas's particles cover, as a message for [`Canvas::composite`]:
    /// 28 bytes a covered pixel (its index, and the depth, colour and body of its particle).
    pub fn fragments(&self) -> Vec<u8> {
        let covered = self.particle.iter().filter(|&&p| p).count();
        let mut out = Vec::with_capacity(covered * FRAGMENT_BYTES);
        for (i, _) in self.particle.iter().enumerate().filter(|(_, p)| **p) {
            out.extend_from_slice(&(i as u64).to_le_bytes());
            out.extend_from_slice(&self.z[i].to_le_bytes());
            for c in self.rgb[i] {
                out.extend_from_slice(&c.to_le_bytes());
            }
            out.extend_from_slice(&self.body[i].to_le_bytes());
        }
        out
    }

    /// Takes in the fragments of a later part ([`Canvas::fragments`] of a canvas of the same
    /// render): each pixel keeps its fragment unless the part's is nearer the viewer, or as
    /// near and of an earlier body (the part comes after every part already in, so among
    /// particles of one body the one already in is earlier in file order; the floor is
    /// earlier than every particle). Parts are taken in in their order, after this canvas's
    /// own particles; the result is the canvas of all of them drawn in file order.
    pub fn composite(&mut self, fragments: &[u8]) -> Result<()> {
        if !fragments.len().is_multiple_of(FRAGMENT_BYTES) {
            return Err(malformed(format!(
                "{} bytes is no whole number of {FRAGMENT_BYTES}-byte fragments",
                fragments.len()
            )));
        }
        let n = self.particle.len();
        for f in fragments.chunks_exact(FRAGMENT_BYTES) {
            let word = |at: usize| [f[at], f[at + 1], f[at + 2], f[at + 3]];
            let float = |at: usize| f32::from_le_bytes(word(at));
            let index = u64::from_le_bytes(std::array::from_fn(|k| f[k]));
            let i = usize::try_from(index)
                .ok()
                .filter(|&i| i < n)
                .ok_or_else(|| malformed(format!("pixel {index} is outside the {n} pixels")))?;
            let depth = float(8);
            let body = u32::from_le_bytes(word(24));
            let wins = depth > self.z[i]
                || (depth == self.z[i] && self.particle[i] && body < self.body[i]);
            if wins {
                self.z[i] = depth;
                self.rgb[i] = [float(12), float(16), float(20)];
                self.particle[i] = true;
                self.body[i] = body;
            }
        }
        Ok(())
    }
}

fn malformed(reason: String) -> IoError {
    IoError::MalformedPreviewPart { reason }
}

#[cfg(test)]
mod tests {
    use super::super::{
        PointSum, PreviewRender, PreviewScene, PreviewSettings, Rgb8Image, render_preview,
    };
    use super::*;

    /// One part's particles: positions, colours and bodies.
    type Part = (Vec<[f32; 3]>, Vec<[u8; 3]>, Vec<u32>);

    fn scene<'a>(p: &'a Part, colliders: &'a [[f32; 3]], radius: f32) -> PreviewScene<'a> {
        PreviewScene {
            positions: &p.0,
            colours: &p.1,
            bodies: &p.2,
            colliders,
            radius,
        }
    }

    /// The render of `parts` apart, as the ranks of a distributed run render it: the light
    /// from the summed point sums, the shadow maps joined by their maximum, part 0's canvas
    /// taking in the others' fragments in order.
    fn render_parts(
        s: &PreviewSettings,
        parts: &[Part],
        colliders: &[[f32; 3]],
        radius: f32,
    ) -> Rgb8Image {
        let material = parts
            .iter()
            .map(|p| PointSum::of(s, &p.0))
            .fold(PointSum::default(), |a, b| a + b);
        let mut renders: Vec<PreviewRender> = parts
            .iter()
            .map(|p| PreviewRender::prepare(s, &scene(p, colliders, radius), material))
            .collect();
        let mut heights = renders[0].shadow_heights_mut().to_vec();
        for r in &mut renders[1..] {
            for (a, b) in heights.iter_mut().zip(r.shadow_heights_mut()) {
                *a = a.max(*b);
            }
        }
        for r in &mut renders {
            r.shadow_heights_mut().copy_from_slice(&heights);
        }
        let canvases: Vec<Canvas> = renders
            .iter()
            .zip(parts)
            .map(|(r, p)| {
                let mut c = r.canvas();
                r.splat_particles(&mut c, &scene(p, colliders, radius));
                c
            })
            .collect();
        let mut it = canvases.into_iter();
        let mut whole = it.next().unwrap();
        for c in it {
            whole.composite(&c.fragments()).unwrap();
        }
        renders[0].finish(whole, colliders)
    }

    /// The parts' particles in file order: body by body, part by part.
    fn in_file_order(parts: &[Part]) -> Part {
        let bodies = parts
            .iter()
            .flat_map(|p| p.2.iter())
            .max()
            .map_or(0, |b| b + 1);
        let mut whole: Part = Default::default();
        for b in 0..bodies {
            for p in parts {
                for i in (0..p.0.len()).filter(|&i| p.2[i] == b) {
                    whole.0.push(p.0[i]);
                    whole.1.push(p.1[i]);
                    whole.2.push(b);
                }
            }
        }
        whole
    }

    fn settings(dim: usize) -> PreviewSettings {
        PreviewSettings {
            width: 96,
            height: 72,
            bounds_min: [0.0; 3],
            bounds_max: [1.0; 3],
            dim,
        }
    }

    #[test]
    fn equal_depths_from_two_parts_resolve_to_the_earlier_in_file_order() {
        let (red, blue) = ([230, 40, 40], [40, 40, 230]);
        let at = [0.5, 0.5, 0.5];
        for dim in [2, 3] {
            let s = settings(dim);
            // Part 0 holds body 1, part 1 body 0: body 0 comes first in the file, so its
            // fragments win the ties; of one body, part 0's do.
            for (bodies, want) in [([1, 0], blue), ([0, 0], red)] {
                let parts = [
                    (vec![at], vec![red], vec![bodies[0]]),
                    (vec![at], vec![blue], vec![bodies[1]]),
                ];
                let img = render_parts(&s, &parts, &[], 0.1);
                let c = img.pixel(48, 36);
                let wanted = |c: [u8; 3]| (c[0] > c[2]) == (want[0] > want[2]);
                assert!(wanted(c), "dim {dim}, bodies {bodies:?}: {c:?}");
                let whole = in_file_order(&parts);
                assert_eq!(img, render_preview(&s, &scene(&whole, &[], 0.1)));
            }
        }
    }

    #[test]
    fn parts_rendered_apart_make_the_whole_render() {
        // Three bodies spread over three parts, every part holding some of each, on a grid
        // of equal depths (2D) and in rows along the camera's view (3D), with a wall.
        let wall: Vec<[f32; 3]> = (0..400)
            .map(|i| [0.1, (i / 20) as f32 * 0.05, (i % 20) as f32 * 0.05])
            .collect();
        let mut parts: Vec<Part> = vec![Default::default(); 3];
        for i in 0..900u32 {
            let t = i as f32;
            let p = [
                0.2 + 0.02 * (i % 30) as f32,
                0.05 + 0.03 * (i / 30) as f32,
                0.5 + 0.2 * (0.37 * t).sin(),
            ];
            let k = (i as usize * 7 + i as usize / 5) % 3;
            let colour = [(i % 251) as u8, 120, (i % 7 * 30) as u8];
            parts[k].0.push(p);
            parts[k].1.push(colour);
            parts[k].2.push(i % 3);
            if i % 10 == 0 {
                // The same point in another part and body: equal depths everywhere it shows.
                parts[(k + 1) % 3].0.push(p);
                parts[(k + 1) % 3].1.push([colour[2], colour[0], 30]);
                parts[(k + 1) % 3].2.push((i + 1) % 3);
            }
        }
        for p in &mut parts {
            // Each part in its file order, body by body.
            let mut order: Vec<usize> = (0..p.0.len()).collect();
            order.sort_by_key(|&i| p.2[i]);
            *p = (
                order.iter().map(|&i| p.0[i]).collect(),
                order.iter().map(|&i| p.1[i]).collect(),
                order.iter().map(|&i| p.2[i]).collect(),
            );
        }
        let whole = in_file_order(&parts);
        for dim in [2, 3] {
            let s = settings(dim);
            let img = render_parts(&s, &parts, &wall, 0.015);
            assert_eq!(
                img,
                render_preview(&s, &scene(&whole, &wall, 0.015)),
                "dim {dim}"
            );
        }
    }

    #[test]
    fn a_damaged_part_is_refused() {
        let s = settings(3);
        let part: Part = (vec![[0.5; 3]], vec![[200; 3]], vec![0]);
        let r = PreviewRender::prepare(&s, &scene(&part, &[], 0.1), PointSum::of(&s, &part.0));
        let mut c = r.canvas();
        r.splat_particles(&mut c, &scene(&part, &[], 0.1));
        let mut bytes = c.fragments();
        assert!(!bytes.is_empty());
        let mut other = r.canvas();
        let e = other.composite(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(e.to_string().contains("fragments"), "{e}");
        bytes[..8].copy_from_slice(&u64::MAX.to_le_bytes());
        let e = other.composite(&bytes).unwrap_err();
        assert!(e.to_string().contains("outside"), "{e}");
    }
}
