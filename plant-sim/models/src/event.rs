//! State events: where inside a step an event indicator changes domain, located by bisection.
//!
//! The FMI convention: an indicator z has two domains, z > 0 and z ≤ 0; an event happens when
//! one of them changes between two points of the integration. [`locate`] brackets the first
//! such change inside a step to within a time tolerance, so the event is handled at most that
//! long after it happened, never before.

/// Most indicators [`crossed`] and the importer handle.
pub const MAX_INDICATORS: usize = 16;

/// The default event-location tolerance, s: the event is handled at most this long after the
/// crossing.
pub const EVENT_TOLERANCE_S: f64 = 1e-10;

/// Whether any indicator changed domain (z > 0 against z ≤ 0) between `before` and `after`.
pub fn crossed(before: &[f64], after: &[f64]) -> bool {
    before
        .iter()
        .zip(after)
        .any(|(b, a)| (*b > 0.0) != (*a > 0.0))
}

/// The shortest step length `s` in (0, `h`] after which `crosses(s)` holds, to within `tol`
/// (the result is at most `tol` past the first crossing), given that `crosses(h)` holds.
///
/// `crosses(s)` integrates from the step's start over `s` and says whether an indicator changed
/// domain; an error from it ends the search.
///
/// ```
/// // z(t) = 0.3 − t crosses at t = 0.3.
/// let s = plant_models::event::locate(1.0, 1e-12, |s| Ok::<_, ()>(0.3 - s <= 0.0)).unwrap();
/// assert!(s >= 0.3 && s - 0.3 <= 1e-12);
/// ```
pub fn locate<E>(
    h: f64,
    tol: f64,
    mut crosses: impl FnMut(f64) -> Result<bool, E>,
) -> Result<f64, E> {
    let (mut before, mut after) = (0.0, h);
    // Bisection halves the bracket each round: 200 rounds reach any tolerance above 2^-200 h.
    for _ in 0..200 {
        if after - before <= tol {
            break;
        }
        let mid = before + 0.5 * (after - before);
        if mid <= before || mid >= after {
            break;
        }
        if crosses(mid)? {
            after = mid;
        } else {
            before = mid;
        }
    }
    Ok(after)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains_follow_the_fmi_convention() {
        assert!(crossed(&[1.0], &[0.0]), "z > 0 to z = 0 is a crossing");
        assert!(crossed(&[-1.0], &[0.5]));
        assert!(!crossed(&[0.0], &[-1.0]), "z = 0 and z < 0 share a domain");
        assert!(!crossed(&[1.0, -1.0], &[2.0, -3.0]));
    }

    #[test]
    fn a_crossing_is_bracketed_from_after_within_the_tolerance() {
        for root in [1e-9, 0.25, 0.999_999] {
            let mut calls = 0;
            let s = locate(1.0, 1e-11, |s| {
                calls += 1;
                Ok::<_, ()>(s >= root)
            })
            .unwrap();
            assert!(s >= root && s - root <= 1e-11, "root {root}: {s}");
            assert!(calls <= 40, "{calls} evaluations");
        }
    }

    #[test]
    fn an_error_ends_the_search() {
        assert_eq!(
            locate(1.0, 1e-9, |_| Err::<bool, _>("failed")),
            Err("failed")
        );
    }
}
