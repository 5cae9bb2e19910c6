//! The EC-PF transition of §3.2 and Table 1: `x_t = f(x_{t−1}) + w_t`, where `f` is defined by
//! `x̂_matched,t = f(x̂_{t−1})`: the move from the last estimate to this frame's exemplar pose
//! drives every particle.
//!
//! Here `f(x) = x ⊕ Δ` with `Δ = x̂_matched,t ⊖ x̂_{t−1}` (angle-aware), so each particle keeps
//! its offset from the estimate while the cloud follows the exemplar evidence, however large
//! the motion since the last frame (dropped frames, a low frame rate, a sudden change of
//! speed).
//!
//! # When the exemplar match is unreliable
//!
//! Each frame's match comes with a confidence `c ∈ [0, 1]` ([`match_confidence`]: 1 for a
//! matching cost at or below `cost_reliable`, 0 at or above `cost_unreliable`, linear between,
//! and 0 when there is no match at all, e.g. no silhouette). The transition blends smoothly
//! towards the smooth model of the classic PF:
//!
//! - drift `Δ = c · (x̂_matched ⊖ x̂_{t−1}) + (1 − c) · Δ_smooth`, where `Δ_smooth` is the
//!   damped constant-velocity drift `damping · (x̂_{t−1} ⊖ x̂_{t−2})` (zero for a random walk);
//! - noise `σ = c · σ_exemplar + (1 − c) · σ_smooth`: tight around a trusted match, as wide as
//!   the classic PF's when there is none.
//!
//! At `c = 1` this is the paper's filter; at `c = 0` it is exactly the classic PF's proposal.
//!
//! # Following the exemplar part of the way
//!
//! The exemplar pose of each frame is read afresh, so its errors do not carry from frame to
//! frame: moving the cloud all the way to it passes its frame-to-frame jitter straight to the
//! estimate. Optionally ([`ConditionalTransition::with_exemplar_gain`]) each DOF takes only a
//! share `g ∈ [0, 1]` of the exemplar's move, `Δ = c · g ⊙ (x̂_matched ⊖ x̂_{t−1}) + (1 − c) ·
//! Δ_smooth`: the cloud then trails the matches by about `(1 − g)/g` frames while the likelihood
//! weights pull it to the images, so the jitter averages out. `g = 1` is the paper's `f`.

use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::filter::Proposal;
use crate::math::{Real, StateVector};
use crate::rng::FilterRng;
use crate::space::StateSpace;

/// Settings of the blend between the exemplar-driven and the smooth transition.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BlendConfig {
    /// Matching cost at or below which the match is fully trusted (`c = 1`).
    pub cost_reliable: Real,
    /// Matching cost at or above which the match is ignored (`c = 0`).
    pub cost_unreliable: Real,
    /// Velocity damping of the smooth model, in `[0, 1]` (0: random walk).
    pub damping: Real,
}

impl Default for BlendConfig {
    /// A match is trusted fully up to a cost of 0.15 and not at all from 0.27: half and nine
    /// tenths of the cost of a match that pairs no point at the default outlier cost of 0.15
    /// (the matching's cost per point is at most twice that).
    fn default() -> Self {
        Self {
            cost_reliable: 0.15,
            cost_unreliable: 0.27,
            damping: 0.0,
        }
    }
}

impl BlendConfig {
    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if !(self.cost_reliable.is_finite()
            && self.cost_unreliable.is_finite()
            && self.cost_reliable < self.cost_unreliable)
        {
            return Err(CoreError::InvalidSetting {
                name: "cost_reliable",
                value: format!(
                    "{} (cost_unreliable {})",
                    self.cost_reliable, self.cost_unreliable
                ),
                expected: "finite thresholds with cost_reliable < cost_unreliable",
            });
        }
        if !(0.0..=1.0).contains(&self.damping) {
            return Err(CoreError::InvalidSetting {
                name: "damping",
                value: self.damping.to_string(),
                expected: "a factor in [0, 1]",
            });
        }
        Ok(())
    }
}

/// Confidence in `[0, 1]` of a match with total cost `cost` (`None`: no match).
pub fn match_confidence(cost: Option<Real>, config: &BlendConfig) -> Real {
    match cost {
        Some(c) if c.is_finite() => {
            let t = (config.cost_unreliable - c) / (config.cost_unreliable - config.cost_reliable);
            t.clamp(0.0, 1.0)
        }
        _ => 0.0,
    }
}

/// The per-frame EC-PF proposal: every particle moves by the same blended drift plus Gaussian
/// noise with the blended per-DOF standard deviation.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionalTransition<const D: usize> {
    /// The drift added to every particle.
    pub drift: StateVector<D>,
    /// Per-DOF noise standard deviation.
    pub sigma: StateVector<D>,
    /// The confidence used for the blend.
    pub confidence: Real,
    /// The exemplar's part of `drift`, `c · (x̂_matched ⊖ x̂_{t−1})`.
    exemplar_part: StateVector<D>,
}

impl<const D: usize> ConditionalTransition<D> {
    /// Builds the transition for one frame.
    ///
    /// - `previous_estimate`, `before_previous`: `x̂_{t−1}` and `x̂_{t−2}` (equal on the second
    ///   frame);
    /// - `matched`: this frame's exemplar pose `x̂_matched,t`, if any;
    /// - `confidence`: from [`match_confidence`] (ignored without a match);
    /// - `sigma_exemplar`, `sigma_smooth`: the noise of the two ends of the blend.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        space: &StateSpace<D>,
        previous_estimate: &StateVector<D>,
        before_previous: &StateVector<D>,
        matched: Option<&StateVector<D>>,
        confidence: Real,
        sigma_exemplar: &StateVector<D>,
        sigma_smooth: &StateVector<D>,
        config: &BlendConfig,
    ) -> Self {
        let c = if matched.is_some() && confidence.is_finite() {
            confidence.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let smooth = space.difference(previous_estimate, before_previous) * config.damping;
        let exemplar = matched.map_or(smooth, |m| space.difference(m, previous_estimate));
        Self {
            drift: exemplar * c + smooth * (1.0 - c),
            sigma: sigma_exemplar * c + sigma_smooth * (1.0 - c),
            confidence: c,
            exemplar_part: exemplar * c,
        }
    }

    /// The same transition with only the share `gain[i]` of the exemplar's move in each DOF
    /// `i` (see the module docs; clamped to `[0, 1]`, NaN counts as 1): the smooth model's part
    /// of the drift and the noise are kept.
    pub fn with_exemplar_gain(mut self, gain: &StateVector<D>) -> Self {
        for i in 0..D {
            let g = if gain[i].is_nan() {
                1.0
            } else {
                gain[i].clamp(0.0, 1.0)
            };
            let kept = self.exemplar_part[i] * g;
            self.drift[i] += kept - self.exemplar_part[i];
            self.exemplar_part[i] = kept;
        }
        self
    }
}

impl<const D: usize> Proposal<D> for ConditionalTransition<D> {
    fn propose(
        &self,
        current: &StateVector<D>,
        _previous: &StateVector<D>,
        rng: &mut FilterRng,
    ) -> StateVector<D> {
        let mut x = current + self.drift;
        for i in 0..D {
            let e: Real = StandardNormal.sample(rng);
            x[i] += self.sigma[i] * e;
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_is_linear_between_the_thresholds() {
        let cfg = BlendConfig {
            cost_reliable: 0.2,
            cost_unreliable: 0.4,
            damping: 0.0,
        };
        assert_eq!(match_confidence(Some(0.1), &cfg), 1.0);
        assert_eq!(match_confidence(Some(0.5), &cfg), 0.0);
        assert!((match_confidence(Some(0.3), &cfg) - 0.5).abs() < 1e-12);
        assert_eq!(match_confidence(None, &cfg), 0.0);
        assert_eq!(match_confidence(Some(Real::NAN), &cfg), 0.0);
        assert!(
            BlendConfig {
                cost_reliable: 0.5,
                ..cfg
            }
            .validate()
            .is_err()
        );
    }

    /// The 2-DOF case of the tests: last estimate (1, 0), the one before (0.5, 0), the match
    /// (3, 1) when there is one, noise 0.01 (exemplar) and 0.2 (smooth), full velocity damping.
    fn two_dof(matched: bool, confidence: Real) -> ConditionalTransition<2> {
        let m = StateVector::<2>::new(3.0, 1.0);
        let cfg = BlendConfig {
            damping: 1.0,
            ..BlendConfig::default()
        };
        ConditionalTransition::new(
            &StateSpace::<2>::euclidean(),
            &StateVector::<2>::new(1.0, 0.0),
            &StateVector::<2>::new(0.5, 0.0),
            matched.then_some(&m),
            confidence,
            &StateVector::<2>::repeat(0.01),
            &StateVector::<2>::repeat(0.2),
            &cfg,
        )
    }

    #[test]
    fn both_ends_of_the_blend() {
        // Fully trusted: the drift is the exemplar's move, the noise the exemplar's.
        let t = two_dof(true, 1.0);
        assert_eq!(t.drift, StateVector::<2>::new(2.0, 1.0));
        assert_eq!(t.sigma, StateVector::<2>::repeat(0.01));
        // No match: exactly the smooth (constant-velocity) model.
        let t = two_dof(false, 1.0);
        assert_eq!(t.drift, StateVector::<2>::new(0.5, 0.0));
        assert_eq!(t.sigma, StateVector::<2>::repeat(0.2));
        // Half way.
        let t = two_dof(true, 0.5);
        assert!((t.drift - StateVector::<2>::new(1.25, 0.5)).norm() < 1e-12);
    }

    #[test]
    fn a_gain_takes_a_share_of_the_exemplar_move_only() {
        let gain = StateVector::<2>::new(0.25, 1.0);
        // Trusted: a quarter of the first DOF's move (2.0), all of the second's (1.0).
        let t = two_dof(true, 1.0).with_exemplar_gain(&gain);
        assert!((t.drift - StateVector::<2>::new(0.5, 1.0)).norm() < 1e-12);
        assert_eq!(t.sigma, StateVector::<2>::repeat(0.01));
        // Half trusted: the smooth half (velocity 0.5, 0) is kept whole.
        let t = two_dof(true, 0.5).with_exemplar_gain(&gain);
        assert!((t.drift - StateVector::<2>::new(0.25 * 1.0 + 0.25, 0.5)).norm() < 1e-12);
        // No match: the gain changes nothing; a gain of 1 (or NaN) is the paper's transition.
        let none = two_dof(false, 1.0);
        assert_eq!(none.clone().with_exemplar_gain(&gain), none);
        let full = two_dof(true, 1.0);
        assert_eq!(
            full.clone()
                .with_exemplar_gain(&StateVector::<2>::new(1.0, Real::NAN)),
            full
        );
        // Out of range clamps: 0 keeps none of the move, 2 all of it.
        let t = full.with_exemplar_gain(&StateVector::<2>::new(-1.0, 2.0));
        assert!((t.drift - StateVector::<2>::new(0.0, 1.0)).norm() < 1e-12);
    }
}
