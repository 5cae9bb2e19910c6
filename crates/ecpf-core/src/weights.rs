//! Log-weights: normalisation by log-sum-exp, the effective sample size, tempered weights of
//! candidates.

use crate::math::Real;

/// What [`normalize_log_weights`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalization {
    /// `log Σ exp(log_w)` before normalisation: with weights that were normalised before the
    /// update, the log of the mean likelihood (the log evidence of the step).
    pub log_sum: Real,
    /// No particle had a finite log-weight (all −∞ or NaN): the weights were reset to uniform.
    pub degenerate: bool,
    /// Number of NaN log-weights, treated as −∞.
    pub nan_count: usize,
}

/// Normalises `log_weights` in place so that `Σ exp = 1` and writes the linear weights into
/// `weights` (same length; it is resized if needed).
///
/// Rules, so that no input produces NaN:
/// - NaN counts as −∞ (reported in [`Normalization::nan_count`]);
/// - if any entry is +∞, those entries share the weight equally and the others get zero;
/// - if every entry is −∞ (or NaN), the weights become uniform and `degenerate` is set; the
///   caller decides whether that means the track is lost;
/// - very negative but finite values (e.g. all −1e300) are fine: only differences matter.
pub fn normalize_log_weights(log_weights: &mut [Real], weights: &mut Vec<Real>) -> Normalization {
    let n = log_weights.len();
    weights.resize(n, 0.0);
    let mut nan_count = 0;
    let mut max = Real::NEG_INFINITY;
    for lw in log_weights.iter_mut() {
        if lw.is_nan() {
            *lw = Real::NEG_INFINITY;
            nan_count += 1;
        }
        if *lw > max {
            max = *lw;
        }
    }
    if n == 0 {
        return Normalization {
            log_sum: Real::NEG_INFINITY,
            degenerate: true,
            nan_count,
        };
    }
    if max == Real::INFINITY {
        let count = log_weights
            .iter()
            .filter(|&&lw| lw == Real::INFINITY)
            .count();
        let share = 1.0 / count as Real;
        for (lw, w) in log_weights.iter_mut().zip(weights.iter_mut()) {
            *w = if *lw == Real::INFINITY { share } else { 0.0 };
            *lw = w.ln();
        }
        return Normalization {
            log_sum: Real::INFINITY,
            degenerate: false,
            nan_count,
        };
    }
    if max == Real::NEG_INFINITY {
        let uniform = 1.0 / n as Real;
        let log_uniform = uniform.ln();
        weights.fill(uniform);
        log_weights.fill(log_uniform);
        return Normalization {
            log_sum: Real::NEG_INFINITY,
            degenerate: true,
            nan_count,
        };
    }
    let mut sum = 0.0;
    for (lw, w) in log_weights.iter().zip(weights.iter_mut()) {
        *w = (*lw - max).exp();
        sum += *w;
    }
    // sum >= 1 because the max entry contributes exp(0) = 1.
    let log_norm = sum.ln();
    let inv = 1.0 / sum;
    for (lw, w) in log_weights.iter_mut().zip(weights.iter_mut()) {
        *lw -= max + log_norm;
        *w *= inv;
    }
    Normalization {
        log_sum: max + log_norm,
        degenerate: false,
        nan_count,
    }
}

/// Effective sample size `1 / Σ w²` of normalised weights. Uniform weights give `N`.
/// Returns 0 for an empty or all-zero slice.
pub fn effective_sample_size(weights: &[Real]) -> Real {
    let sum_sq: Real = weights.iter().map(|w| w * w).sum();
    if sum_sq > 0.0 { 1.0 / sum_sq } else { 0.0 }
}

/// Weights of candidates from their log-likelihoods, tempered: `weights[i] ∝
/// exp(log_likelihoods[i] / temperature)`, normalised to sum 1, with 0 for a non-finite
/// log-likelihood. A temperature of 0 (or below, or NaN) puts all the weight on the most
/// likely candidate, and `+∞` spreads it evenly over the finite ones. Returns the index of
/// the most likely candidate (the first of equals), `None` when no log-likelihood is finite
/// (the weights are then all 0). `weights` is resized to the candidates' count.
pub fn tempered_weights(
    log_likelihoods: &[Real],
    temperature: Real,
    weights: &mut Vec<Real>,
) -> Option<usize> {
    weights.clear();
    weights.resize(log_likelihoods.len(), 0.0);
    let (best, best_ll) = log_likelihoods
        .iter()
        .enumerate()
        .filter(|(_, ll)| ll.is_finite())
        .fold(None, |acc: Option<(usize, Real)>, (i, &ll)| match acc {
            Some((_, b)) if b >= ll => acc,
            _ => Some((i, ll)),
        })?;
    if temperature > 0.0 {
        let mut log_weights: Vec<Real> = log_likelihoods
            .iter()
            .map(|&ll| {
                if ll.is_finite() {
                    (ll - best_ll) / temperature
                } else {
                    Real::NEG_INFINITY
                }
            })
            .collect();
        normalize_log_weights(&mut log_weights, weights);
    } else {
        weights[best] = 1.0;
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tempered_weights_from_the_most_likely_alone_to_even() {
        let ll = [
            -3.0,
            Real::NAN,
            -1.0,
            -1.0 - 2.0_f64.ln(),
            Real::NEG_INFINITY,
        ];
        let mut w = Vec::new();
        // T = 0: the first most likely takes everything.
        assert_eq!(tempered_weights(&ll, 0.0, &mut w), Some(2));
        assert_eq!(w, vec![0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(tempered_weights(&[-1.0, -1.0], 0.0, &mut w), Some(0));
        assert_eq!(w, vec![1.0, 0.0]);
        // T = 1: the likelihoods themselves, normalised (1/e², 1, 1/2 over their sum).
        assert_eq!(tempered_weights(&ll, 1.0, &mut w), Some(2));
        let sum = (-2.0_f64).exp() + 1.0 + 0.5;
        for (got, want) in w
            .iter()
            .zip([(-2.0_f64).exp() / sum, 0.0, 1.0 / sum, 0.5 / sum, 0.0])
        {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // T = ∞: even over the finite ones.
        assert_eq!(tempered_weights(&ll, Real::INFINITY, &mut w), Some(2));
        for (got, want) in w.iter().zip([1.0 / 3.0, 0.0, 1.0 / 3.0, 1.0 / 3.0, 0.0]) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // Nothing finite: no candidate.
        assert_eq!(
            tempered_weights(&[Real::NAN, Real::INFINITY], 3.0, &mut w),
            None
        );
        assert_eq!(w, vec![0.0, 0.0]);
        assert_eq!(tempered_weights(&[], 3.0, &mut w), None);
    }

    #[test]
    fn all_minus_infinity_gives_uniform_and_flags_degenerate() {
        let mut lw = vec![Real::NEG_INFINITY; 4];
        let mut w = Vec::new();
        let n = normalize_log_weights(&mut lw, &mut w);
        assert!(n.degenerate);
        assert!(w.iter().all(|&x| x == 0.25));
        assert!(lw.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn all_minus_1e300_is_uniform_not_degenerate() {
        let mut lw = vec![-1e300; 5];
        let mut w = Vec::new();
        let n = normalize_log_weights(&mut lw, &mut w);
        assert!(!n.degenerate);
        for &x in &w {
            assert!((x - 0.2).abs() < 1e-15);
        }
    }

    #[test]
    fn nan_and_infinities() {
        let mut lw = vec![Real::NAN, 0.0, Real::INFINITY, Real::INFINITY];
        let mut w = Vec::new();
        let n = normalize_log_weights(&mut lw, &mut w);
        assert_eq!(n.nan_count, 1);
        assert_eq!(w, vec![0.0, 0.0, 0.5, 0.5]);
        let mut lw = vec![Real::NAN, Real::ln(3.0), 0.0];
        let n = normalize_log_weights(&mut lw, &mut w);
        assert!(!n.degenerate);
        assert!((w[1] - 0.75).abs() < 1e-15 && (w[2] - 0.25).abs() < 1e-15 && w[0] == 0.0);
        assert!((n.log_sum - Real::ln(4.0)).abs() < 1e-15);
    }

    #[test]
    fn ess_of_uniform_is_n() {
        let w = vec![0.01; 100];
        assert!((effective_sample_size(&w) - 100.0).abs() < 1e-9);
        assert!((effective_sample_size(&[1.0, 0.0, 0.0]) - 1.0).abs() < 1e-15);
    }
}
