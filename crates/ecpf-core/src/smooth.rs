//! Offline, zero-phase smoothing of an estimated trajectory.
//!
//! A causal filter's estimate at time `t` sees only the frames up to `t`, so the frame-to-frame
//! jitter of its observations reaches the estimate, and a causal average of it lags. When the
//! whole take is available (offline use), each estimate can instead be averaged with its
//! neighbours on both sides: a Gaussian kernel in time, centred on the frame, neither lags nor
//! leads.
//!
//! The kernel works on timestamps, not on frame indices, so dropped frames and uneven frame
//! rates are weighted by their true distance in time. It never averages across a segment
//! boundary (a re-initialisation of the filter, where the trajectory jumps on purpose), and
//! angles are averaged on the circle ([`StateSpace::weighted_mean`]).

use crate::error::{CoreError, Result};
use crate::math::{Real, StateVector};
use crate::space::StateSpace;

/// The kernel reaches this many standard deviations to each side; beyond, weights are below
/// 1.2 % of the centre's and are left out.
pub const KERNEL_REACH_SIGMAS: Real = 3.0;

/// Smooths `states` (taken at `times_s`, non-decreasing, s) with a Gaussian kernel of standard
/// deviation `sigma_s` (s). `segment_start[i]` is true where a new segment begins (frame 0
/// always does): no state is averaged with one of another segment. `sigma_s = 0` returns the
/// states unchanged.
///
/// Each output is the [`StateSpace::weighted_mean`] of the states of its segment within
/// [`KERNEL_REACH_SIGMAS`]` · sigma_s` of it, weighted `exp(−Δt² / 2σ²)`, pinned into `space`.
///
/// # Errors
///
/// [`CoreError::LengthMismatch`] when the slices differ in length,
/// [`CoreError::OutOfRange`] for a negative or non-finite `sigma_s`, and
/// [`CoreError::NonFinite`] or [`CoreError::OutOfRange`] for a time that is not finite or
/// earlier than the one before it.
///
/// # Example
///
/// ```
/// use ecpf_core::{StateSpace, StateVector, smooth_trajectory};
///
/// let space = StateSpace::<1>::euclidean();
/// let times_s: Vec<f64> = (0..5).map(|i| i as f64 * 0.1).collect();
/// // A constant 1 with one outlier at t = 0.2 s.
/// let states: Vec<StateVector<1>> = [1.0, 1.0, 4.0, 1.0, 1.0]
///     .iter()
///     .map(|&v| StateVector::<1>::new(v))
///     .collect();
/// let starts = [true, false, false, false, false];
/// let smoothed = smooth_trajectory(&space, &times_s, &states, &starts, 0.1)?;
/// assert!(smoothed[2][0] < 2.5 && smoothed[2][0] > 1.0);
/// # Ok::<(), ecpf_core::CoreError>(())
/// ```
pub fn smooth_trajectory<const D: usize>(
    space: &StateSpace<D>,
    times_s: &[Real],
    states: &[StateVector<D>],
    segment_start: &[bool],
    sigma_s: Real,
) -> Result<Vec<StateVector<D>>> {
    for (what, len) in [
        ("times_s", times_s.len()),
        ("segment_start", segment_start.len()),
    ] {
        if len != states.len() {
            return Err(CoreError::LengthMismatch {
                what,
                expected: states.len(),
                got: len,
            });
        }
    }
    if !(sigma_s.is_finite() && sigma_s >= 0.0) {
        return Err(CoreError::OutOfRange {
            field: "sigma_s".to_string(),
            value: sigma_s,
            expected: "a finite number of seconds ≥ 0".to_string(),
        });
    }
    for (i, &t) in times_s.iter().enumerate() {
        if !t.is_finite() {
            return Err(CoreError::NonFinite {
                field: format!("times_s[{i}]"),
                value: t,
            });
        }
        if i > 0 && t < times_s[i - 1] {
            return Err(CoreError::OutOfRange {
                field: format!("times_s[{i}]"),
                value: t,
                expected: format!("≥ the time before it ({} s)", times_s[i - 1]),
            });
        }
    }
    if sigma_s == 0.0 {
        return Ok(states.to_vec());
    }
    // The segment of each state, as the index of its first state.
    let mut segment = Vec::with_capacity(states.len());
    let mut first = 0;
    for (i, &start) in segment_start.iter().enumerate() {
        if start {
            first = i;
        }
        segment.push(first);
    }
    let reach_s = KERNEL_REACH_SIGMAS * sigma_s;
    let mut weights = Vec::new();
    let mut out = Vec::with_capacity(states.len());
    let mut lo = 0;
    let mut hi = 0;
    for i in 0..states.len() {
        let t = times_s[i];
        lo = lo.max(segment[i]);
        while times_s[lo] < t - reach_s {
            lo += 1;
        }
        hi = hi.max(i);
        while hi + 1 < states.len()
            && segment[hi + 1] == segment[i]
            && times_s[hi + 1] <= t + reach_s
        {
            hi += 1;
        }
        weights.clear();
        weights.extend(times_s[lo..=hi].iter().map(|&u| {
            let z = (u - t) / sigma_s;
            (-0.5 * z * z).exp()
        }));
        // The centre's weight is 1, so the total is positive and the mean exists.
        let mut x = space
            .weighted_mean(&states[lo..=hi], &weights)
            .unwrap_or(states[i]);
        space.clamp(&mut x);
        out.push(x);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::PI;

    fn line(values: &[Real]) -> Vec<StateVector<1>> {
        values.iter().map(|&v| StateVector::<1>::new(v)).collect()
    }

    fn starts(n: usize, at: &[usize]) -> Vec<bool> {
        (0..n).map(|i| i == 0 || at.contains(&i)).collect()
    }

    #[test]
    fn a_straight_line_is_kept_without_lag() {
        // Zero phase: a constant-velocity ramp is its own smoothed version, away from the ends
        // (within the kernel's truncation; a lag of one frame would be 33 mm here).
        let space = StateSpace::<1>::euclidean();
        let times: Vec<Real> = (0..100).map(|i| i as Real / 60.0).collect();
        let states = line(&times.iter().map(|t| 2.0 * t).collect::<Vec<_>>());
        let out = smooth_trajectory(&space, &times, &states, &starts(100, &[]), 0.05).unwrap();
        for i in 20..80 {
            assert!((out[i][0] - states[i][0]).abs() < 1e-3, "frame {i}");
        }
    }

    #[test]
    fn jitter_shrinks() {
        let space = StateSpace::<1>::euclidean();
        let times: Vec<Real> = (0..200).map(|i| i as Real / 60.0).collect();
        let jitter: Vec<Real> = (0..200)
            .map(|i| if i % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let out =
            smooth_trajectory(&space, &times, &line(&jitter), &starts(200, &[]), 0.1).unwrap();
        let rms = (out.iter().map(|x| x[0] * x[0]).sum::<Real>() / 200.0).sqrt();
        assert!(rms < 0.01, "rms {rms}");
    }

    #[test]
    fn segments_are_not_mixed() {
        let space = StateSpace::<1>::euclidean();
        let times: Vec<Real> = (0..40).map(|i| i as Real / 60.0).collect();
        let values: Vec<Real> = (0..40).map(|i| if i < 20 { 0.0 } else { 5.0 }).collect();
        let out =
            smooth_trajectory(&space, &times, &line(&values), &starts(40, &[20]), 0.2).unwrap();
        assert_eq!(out[19][0], 0.0);
        assert_eq!(out[20][0], 5.0);
        // Without the boundary the step is blurred.
        let blurred =
            smooth_trajectory(&space, &times, &line(&values), &starts(40, &[]), 0.2).unwrap();
        assert!(blurred[19][0] > 1.0);
    }

    #[test]
    fn time_gaps_weigh_by_time_not_by_index() {
        // Frames 0..10 at 60 Hz, then a gap of one second: the far side barely counts.
        let space = StateSpace::<1>::euclidean();
        let mut times: Vec<Real> = (0..10).map(|i| i as Real / 60.0).collect();
        times.extend((0..10).map(|i| 1.0 + i as Real / 60.0));
        let values: Vec<Real> = (0..20).map(|i| if i < 10 { 0.0 } else { 1.0 }).collect();
        let out =
            smooth_trajectory(&space, &times, &line(&values), &starts(20, &[]), 0.05).unwrap();
        assert_eq!(out[9][0], 0.0);
        assert_eq!(out[10][0], 1.0);
    }

    #[test]
    fn angles_average_on_the_circle() {
        let space = StateSpace::<1>::new([Real::NEG_INFINITY], [Real::INFINITY], [true]);
        let times = [0.0, 1.0 / 60.0, 2.0 / 60.0];
        let values = [PI - 0.01, -PI + 0.01, PI - 0.01];
        let out = smooth_trajectory(&space, &times, &line(&values), &starts(3, &[]), 0.05).unwrap();
        for x in out {
            assert!(x[0].abs() > PI - 0.02, "{}", x[0]);
        }
    }

    #[test]
    fn zero_sigma_is_the_identity_and_bad_input_is_refused() {
        let space = StateSpace::<1>::euclidean();
        let states = line(&[1.0, 3.0]);
        let out = smooth_trajectory(&space, &[0.0, 0.1], &states, &starts(2, &[]), 0.0).unwrap();
        assert_eq!(out, states);
        let err = |t: &[Real], s: Real| {
            smooth_trajectory(&space, t, &states, &starts(2, &[]), s).unwrap_err()
        };
        assert!(matches!(err(&[0.0], 0.1), CoreError::LengthMismatch { .. }));
        assert!(matches!(
            err(&[0.1, 0.0], 0.1),
            CoreError::OutOfRange { .. }
        ));
        assert!(matches!(
            err(&[0.0, Real::NAN], 0.1),
            CoreError::NonFinite { .. }
        ));
        assert!(matches!(
            err(&[0.0, 0.1], -1.0),
            CoreError::OutOfRange { .. }
        ));
        assert!(matches!(
            err(&[0.0, 0.1], Real::NAN),
            CoreError::OutOfRange { .. }
        ));
    }
}
