//! Physics verification: every `firn validate` case must pass (numbers in docs/validation.md).

fn check(case: &str) {
    let pool = firn::run::pool(2);
    let r = firn::validate::run_case(case, pool).unwrap_or_else(|e| panic!("{case}: {e}"));
    println!("{r}");
    assert!(r.pass, "{r}");
}

#[test]
fn zero_stress_at_rest() {
    check("zero-stress-at-rest");
}

#[test]
fn mass_is_conserved() {
    check("mass-conservation");
}

#[test]
fn linear_momentum_is_conserved_over_500_steps() {
    check("linear-momentum");
}

#[test]
fn mls_keeps_angular_momentum_over_1000_steps() {
    check("angular-momentum-mls");
}

#[test]
fn apic_keeps_angular_momentum_over_1000_steps() {
    check("angular-momentum-apic");
}

#[test]
fn pic_loses_more_than_ten_percent_of_angular_momentum() {
    check("angular-momentum-pic");
}

#[test]
fn rigid_translation_is_preserved() {
    check("rigid-translation");
}

#[test]
fn hydrostatic_column_matches_rho_g_depth() {
    check("hydrostatic-column");
}

#[test]
fn vibrating_bar_period_and_amplitude() {
    check("vibrating-bar");
}

#[test]
fn one_and_two_threads_give_the_same_bits() {
    check("thread-determinism");
}

#[test]
fn huge_domain_allocates_only_touched_blocks() {
    check("sparse-domain");
}

#[test]
fn granular_column_collapse_follows_lube_2005() {
    check("column-collapse");
}

#[test]
fn a_sand_heap_stands_up_to_its_friction_angle() {
    check("critical-slope");
}

#[test]
fn a_flowing_sand_layer_meets_the_cones_flow_friction() {
    check("flow-friction");
}

#[test]
fn a_poured_sand_pile_rests_at_its_flow_arrest_angle() {
    check("angle-of-repose");
}

#[test]
fn a_3d_sand_column_on_the_plane_strain_cone_follows_lube_2004() {
    check("column-collapse-3d");
}

#[test]
fn every_listed_case_is_covered() {
    // The cases above, `viscous-shear-decay` (asserted in firn-validate's own tests),
    // `inertial-flow` (about 2 minutes: run by `firn validate`) and the four `fracture-*`
    // cases, whose cheap versions are in tests/fracture.rs.
    assert_eq!(firn::validate::CASES.len(), 22);
}
