//! The `id` column of `particles_NNNN.ply` follows particles, not rows: a falling block and an
//! emitted stream are re-ordered by block every step, and the ids must still track them.

use std::collections::HashMap;
use std::path::Path;

mod common;
use common::{run, tempdir};

const SCENE: &str = r#"
dim = 2
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
dx = 0.015625
[sim]
fps = 240
frames = 12
[[body]]
name = "water"
preset = "water"
[body.shape]
type = "box"
min = [0.1, 0.1]
max = [0.4, 0.5]
[[body]]
name = "jelly"
preset = "jelly"
velocity = [1.0, -2.0]
[body.shape]
type = "sphere"
centre = [0.7, 0.6]
radius = 0.1
[[emitter]]
body = "water"
min = [0.45, 0.8]
max = [0.55, 0.82]
flow_rate = 0.1
velocity = [0.0, -1.0]
"#;

/// Per frame: id -> (row, position, speed).
type Frame = HashMap<u32, (usize, [f64; 2], f64)>;

fn frame(out: &Path, k: u32) -> Frame {
    let ply = firn::io::read_ply(&out.join(format!("particles_{k:04}.ply"))).unwrap();
    let col = |name: &str| ply.column(name).unwrap();
    let (id, x, y, vx, vy) = (col("id"), col("x"), col("y"), col("vx"), col("vy"));
    let mut f = Frame::new();
    for i in 0..ply.count {
        assert_eq!(id[i].fract(), 0.0);
        let prev = f.insert(id[i] as u32, (i, [x[i], y[i]], vx[i].hypot(vy[i])));
        assert!(prev.is_none(), "frame {k}: id {} appears twice", id[i]);
    }
    f
}

#[test]
fn ids_are_unique_persist_and_follow_their_particles() {
    let dir = tempdir("ids");
    let scene = dir.join("scene.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let out = dir.join("out");
    run(&scene, &out, &[]);

    let dt = 1.0 / 240.0;
    let mut moved_rows = 0;
    let mut prev = frame(&out, 0);
    for k in 1..=12 {
        let next = frame(&out, k);
        assert!(
            next.len() > prev.len(),
            "frame {k}: the emitter must add particles"
        );
        // Ids are handed out densely: the bodies' particles first, emitted ones after.
        let mut ids: Vec<u32> = next.keys().copied().collect();
        ids.sort_unstable();
        assert!(ids.iter().copied().eq(0..next.len() as u32), "frame {k}");
        for (id, &(row, x0, s0)) in &prev {
            let Some(&(row1, x1, s1)) = next.get(id) else {
                panic!("frame {k}: id {id} of frame {} vanished", k - 1);
            };
            moved_rows += usize::from(row != row1);
            // Within a frame a particle moves at most its speed times the frame time. The
            // larger of the speeds at the two ends stands for it, with 5% for the speed
            // changing in between (frames are short: at 240 fps the worst particle moves
            // 1.017 times that; ids that followed rows would jump by tenths of the domain).
            let d = (x1[0] - x0[0]).hypot(x1[1] - x0[1]);
            let bound = 1.05 * s0.max(s1) * dt + 1e-6;
            assert!(
                d <= bound,
                "frame {k}: id {id} moved {d:.4} m, more than {bound:.4} m"
            );
        }
        prev = next;
    }
    // The rows really were shuffled (re-binning, emission), so the check above is not
    // satisfied by ids that merely count rows.
    assert!(moved_rows > 1000, "only {moved_rows} row changes");
}
