//! Headings (radians, as `Pose::heading` carries them): the remainder of a
//! turn, as the world and the agents both take it. libm's `fmod` is a call
//! of some 30 instructions; for an angle within one turn, nearly every
//! heading and bearing, `%` returns the angle itself, so that call is
//! skipped and the bits are the library's.
//!
//! ```
//! use ikt_wire::angle::{rem_euclid_tau, rem_tau};
//! use std::f64::consts::TAU;
//! assert_eq!(rem_tau(-1.0), -1.0 % TAU);
//! assert_eq!(rem_euclid_tau(-1.0), (-1.0f64).rem_euclid(TAU));
//! assert_eq!(rem_euclid_tau(7.0), 7.0f64.rem_euclid(TAU));
//! ```

use std::f64::consts::TAU;

/// `a % TAU`, bit for bit.
#[inline(always)]
pub fn rem_tau(a: f64) -> f64 {
    if a.abs() < TAU {
        a
    } else {
        a % TAU
    }
}

/// `a.rem_euclid(TAU)`, bit for bit: in [0, TAU).
#[inline(always)]
pub fn rem_euclid_tau(a: f64) -> f64 {
    let r = rem_tau(a);
    if r < 0.0 {
        r + TAU
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// The shortcuts against the library's `%` and `rem_euclid`, bit for bit.
    fn same_as_fmod(a: f64) -> Result<(), proptest::test_runner::TestCaseError> {
        proptest::prop_assert_eq!(rem_tau(a).to_bits(), (a % TAU).to_bits(), "{}", a);
        proptest::prop_assert_eq!(rem_euclid_tau(a).to_bits(), a.rem_euclid(TAU).to_bits(), "{}", a);
        Ok(())
    }

    #[test]
    fn angle_shortcuts_are_fmod_at_the_edges() {
        for a in [0.0, -0.0, PI, -PI, TAU, -TAU, 2.0 * TAU, f64::INFINITY, f64::NAN, f64::MIN_POSITIVE] {
            for a in [a, -a, f64::from_bits(a.to_bits().wrapping_sub(1)), f64::from_bits(a.to_bits() + 1)] {
                same_as_fmod(a).unwrap();
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn angle_shortcuts_are_fmod(a in -40.0..40.0f64, b in proptest::num::f64::ANY) {
            same_as_fmod(a)?;
            same_as_fmod(b)?;
        }
    }
}
