//! Errors of the stepper.

/// What can stop a simulation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The configuration is inconsistent (names the field and value).
    #[error("invalid simulation setting `{field}` = {value}: {reason}")]
    Config {
        /// Setting name, as in scene files.
        field: &'static str,
        /// The offending value, printed.
        value: String,
        /// Why it is refused.
        reason: String,
    },
    /// A fixed time step above the stable limit (a step equal to the limit is allowed). Both
    /// are printed with as many digits as it takes to tell them apart, and the excess as a
    /// percentage.
    #[error(
        "dt = {dt:.digits$e} s exceeds the stable limit {limit:.digits$e} s by {excess} (cfl \
         {cfl} * dx {dx:.4e} m / (wave speed {wave_speed:.3e} m/s + max speed {max_speed:.3e} \
         m/s)); lower dt or omit it to use the adaptive step",
        digits = distinct_digits(*.dt, *.limit),
        excess = percent(.dt / .limit - 1.0),
    )]
    DtTooLarge {
        /// The requested step (s).
        dt: f64,
        /// The stable limit (s).
        limit: f64,
        /// CFL number used.
        cfl: f32,
        /// Grid spacing (m).
        dx: f32,
        /// Fastest material wave speed (m/s).
        wave_speed: f32,
        /// Fastest particle speed (m/s).
        max_speed: f32,
    },
    /// A particle state became unphysical: the run stops at the step where it happened.
    #[error(
        "simulation diverged at step {step} (t = {time:.6} s): body `{body}` particle {particle}: {cause}"
    )]
    Diverged {
        /// Step index (0-based) during which the failure appeared.
        step: u64,
        /// Simulated time at the start of that step (s).
        time: f64,
        /// Body name.
        body: String,
        /// Particle index inside the body (in the body's current order).
        particle: usize,
        /// Likely cause, in words.
        cause: String,
    },
    /// A particle left the simulation domain. Every face has a wall layer that stops motion
    /// into it, so the particle was pushed through one; the message says how that happens.
    #[error(
        "body `{body}` particle {particle} left the domain at step {step} (t = {time:.6} s), \
         position {position:?}, through the {face} wall ({wall}): {advice}",
        advice = left_domain_advice(*.wall_thickness, *.colliders),
    )]
    LeftDomain {
        /// Step index.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Body name.
        body: String,
        /// Particle index inside the body.
        particle: usize,
        /// Where it went (m).
        position: Vec<f32>,
        /// The face it crossed.
        face: crate::config::Face,
        /// That face's boundary condition.
        wall: crate::config::WallKind,
        /// Thickness of the wall layers (nodes).
        wall_thickness: u32,
        /// Whether the scene has colliders (one reaching into a wall layer overrides the wall).
        colliders: bool,
    },
    /// An emitter owes more particles in one step than the limit, or a count that is not a
    /// finite number.
    #[error(
        "emitter {emitter} (body `{body}`) would add {per_step:.3e} particles in step {step} \
         (t = {time:.6} s; {rate:.3e} particles/s), more than the {limit} one step may add; \
         lower its flow_rate"
    )]
    EmissionTooLarge {
        /// Step index.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Emitter index, in scene order.
        emitter: usize,
        /// Name of the body it feeds.
        body: String,
        /// Its rate (particles per second).
        rate: f64,
        /// The particles owed in that step (may be infinite or NaN).
        per_step: f64,
        /// [`crate::MAX_EMITTED_PER_STEP`].
        limit: usize,
    },
    /// The simulation has handed out every `u32` particle id (2^32 particles created).
    #[error(
        "particle ids exhausted at step {step} (t = {time:.6} s): {wanted} more particles would \
         take ids past {max}; shorten the emission or lower its rate",
        max = u32::MAX
    )]
    IdsExhausted {
        /// Step index.
        step: u64,
        /// Simulated time (s).
        time: f64,
        /// Particles that could not get an id.
        wanted: u64,
    },
    /// A saved state does not fit the simulation it is restored into.
    #[error("cannot restore the saved state: {reason}")]
    Restore {
        /// What does not fit.
        reason: String,
    },
}

/// How a particle gets through a wall layer of `thickness` nodes, and what to change.
fn left_domain_advice(thickness: u32, colliders: bool) -> String {
    let layer = format!(
        "the wall layer (the {thickness} nodes nearest the face) stops motion into it, so the \
         particle was pushed through"
    );
    if colliders {
        format!(
            "{layer}, by a collider reaching into the layer (a collider overrides the wall where \
             they overlap) or by a step too long for its speed; keep colliders and their paths \
             clear of the wall layer, or lower cfl (or dt)"
        )
    } else {
        format!(
            "{layer} by a step too long for its speed; lower cfl (or dt), or thicken the walls \
             (wall_thickness)"
        )
    }
}

/// The fewest decimals (3 to 9, in scientific notation) that print `a` and `b` differently.
fn distinct_digits(a: f64, b: f64) -> usize {
    (3..9)
        .find(|&d| format!("{a:.d$e}") != format!("{b:.d$e}"))
        .unwrap_or(9)
}

/// A fraction as a percentage to two significant digits (`0.032%`, `5.0%`, `540%`).
fn percent(x: f64) -> String {
    let p = 100.0 * x;
    let decimals = if p.is_finite() && p > 0.0 {
        (1 - p.log10().floor() as i32).clamp(0, 9) as usize
    } else {
        1
    };
    format!("{p:.decimals$}%")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_print_with_the_digits_that_tell_them_apart() {
        assert_eq!(distinct_digits(1.5630e-3, 1.5626e-3), 4);
        assert_eq!(distinct_digits(2.0, 1.0), 3);
        assert_eq!(distinct_digits(1.0, 1.0), 9);
        assert_eq!(percent(3.2e-4), "0.032%");
        assert_eq!(percent(0.05), "5.0%");
        assert_eq!(percent(5.4), "540%");
    }
}
