//! Cheap end-to-end fracture checks (coarse 2D versions of the `fracture-*` validation cases;
//! numbers in docs/validation.md).

use firn::validate::fracture::{notched_bar, notched_plate, pane_impact};
use std::sync::Arc;

fn pool() -> Arc<rayon::ThreadPool> {
    firn::run::pool(2)
}

#[test]
fn a_fast_glass_impact_creates_no_energy() {
    // Before the fix the pane's KE + elastic energy reached 2.6x the collider's work.
    let o = pane_impact(pool(), 8.0, 1.0 / 128.0, 0.012).unwrap();
    println!("{o:?}");
    assert!(o.work > 100.0 && o.broken > o.particles / 2, "{o:?}");
    assert!(o.max_excess <= 1e-3 * o.work, "{o:?}");
    assert!(o.energy < o.work, "{o:?}");
}

#[test]
fn a_notched_plate_cracks_from_the_tip_across() {
    let dx = 1.0 / 128.0;
    let o = notched_plate(pool(), dx, 0.02).unwrap();
    println!("{o:?}");
    assert!(!o.first.is_empty(), "{o:?}");
    assert!(o.first_distance <= 3.0 * dx, "{o:?}");
    assert!(o.crossed >= 0.95 && o.separated, "{o:?}");
}

#[test]
fn fragments_rise_with_impact_speed() {
    let counts: Vec<usize> = [0.5, 1.0, 2.0]
        .iter()
        .map(|&s| {
            pane_impact(pool(), s, 1.0 / 128.0, 0.015)
                .unwrap()
                .fragments
        })
        .collect();
    println!("{counts:?}");
    assert!(counts.windows(2).all(|w| w[1] > w[0]), "{counts:?}");
}

#[test]
fn dissipated_energy_per_crack_area_agrees_at_dx_and_half_dx() {
    let coarse = notched_bar(pool(), 1.0 / 64.0, 0.03).unwrap();
    let fine = notched_bar(pool(), 1.0 / 128.0, 0.03).unwrap();
    println!("{coarse:?}\n{fine:?}");
    // One crack through the net section in both.
    assert!(
        coarse.pieces == 2 && fine.pieces == 2,
        "{coarse:?} {fine:?}"
    );
    let err = (fine.per_area - coarse.per_area).abs() / coarse.per_area;
    assert!(err <= 0.2, "{} vs {} J/m^2", coarse.per_area, fine.per_area);
}
