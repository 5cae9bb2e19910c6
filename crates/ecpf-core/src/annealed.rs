//! The annealed particle filter of Deutscher, Blake & Reid (CVPR 2000): see [`AnnealedParticleFilter`].

use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result};
use crate::filter::{
    FilterConfig, Likelihood, ParticleSet, Proposal, StepReport, evaluate_log_likelihoods,
    gaussian_cloud, propose_all,
};
use crate::math::{Real, StateVector};
use crate::resample::Resampler;
use crate::rng::{FilterRng, RESAMPLING_STREAM, stream_rng};
use crate::space::StateSpace;
use crate::weights::{effective_sample_size, normalize_log_weights};

/// Settings of the annealing schedule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnnealingConfig {
    /// Number of layers per frame, M.
    pub layers: usize,
    /// Target survival rate `N_eff / N` of each layer, α in (0, 1).
    pub survival_rate: Real,
    /// Noise scale factor from one layer to the next.
    pub noise_decay: Real,
    /// Upper end of the β search; a layer whose survival rate stays above α even at this β
    /// uses it.
    pub beta_max: Real,
}

impl Default for AnnealingConfig {
    fn default() -> Self {
        Self {
            layers: 5,
            survival_rate: 0.5,
            noise_decay: std::f64::consts::FRAC_1_SQRT_2,
            beta_max: 1e6,
        }
    }
}

impl AnnealingConfig {
    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if self.layers == 0 {
            return Err(CoreError::InvalidSetting {
                name: "layers",
                value: "0".to_string(),
                expected: "at least 1 layer",
            });
        }
        if !(self.survival_rate > 0.0 && self.survival_rate < 1.0) {
            return Err(CoreError::InvalidSetting {
                name: "survival_rate",
                value: self.survival_rate.to_string(),
                expected: "a rate in (0, 1)",
            });
        }
        if !(self.noise_decay > 0.0 && self.noise_decay <= 1.0) {
            return Err(CoreError::InvalidSetting {
                name: "noise_decay",
                value: self.noise_decay.to_string(),
                expected: "a factor in (0, 1]",
            });
        }
        if !(self.beta_max > 0.0 && self.beta_max.is_finite()) {
            return Err(CoreError::InvalidSetting {
                name: "beta_max",
                value: self.beta_max.to_string(),
                expected: "a finite β > 0",
            });
        }
        Ok(())
    }
}

/// The β in `[0, beta_max]` at which `N_eff(w ∝ exp(β ℓ)) / N` is closest to `alpha`, by
/// bisection on `log β` (survival falls monotonically as β grows). `weights` is scratch.
/// Returns `(β, survival rate at β)`.
pub fn anneal_beta(
    log_likelihoods: &[Real],
    alpha: Real,
    beta_max: Real,
    weights: &mut Vec<Real>,
) -> (Real, Real) {
    let n = log_likelihoods.len();
    if n == 0 {
        return (0.0, 1.0);
    }
    let max = log_likelihoods
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(Real::NEG_INFINITY, Real::max);
    if max == Real::NEG_INFINITY {
        return (0.0, 1.0);
    }
    weights.resize(n, 0.0);
    let survival = |beta: Real, weights: &mut Vec<Real>| -> Real {
        let mut sum = 0.0;
        let mut sum_sq = 0.0;
        for (w, &ll) in weights.iter_mut().zip(log_likelihoods) {
            let v = if ll.is_finite() {
                (beta * (ll - max)).exp()
            } else {
                0.0
            };
            *w = v;
            sum += v;
            sum_sq += v * v;
        }
        if sum_sq > 0.0 {
            sum * sum / sum_sq / n as Real
        } else {
            0.0
        }
    };
    let at_max = survival(beta_max, weights);
    if at_max >= alpha {
        return (beta_max, at_max);
    }
    // Bracket in log space: lo has survival >= alpha, hi has survival < alpha.
    let mut lo = beta_max * 1e-12;
    let mut hi = beta_max;
    if survival(lo, weights) < alpha {
        return (lo, survival(lo, weights));
    }
    for _ in 0..40 {
        let mid = (lo * hi).sqrt();
        if survival(mid, weights) >= alpha {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi / lo < 1.0 + 1e-4 {
            break;
        }
    }
    let s = survival(lo, weights);
    (lo, s)
}

/// Diffusion of one annealing layer: independent Gaussian noise with per-DOF σ.
struct LayerNoise<'a, const D: usize> {
    sigma: &'a StateVector<D>,
    scale: Real,
}

impl<const D: usize> Proposal<D> for LayerNoise<'_, D> {
    fn propose(
        &self,
        current: &StateVector<D>,
        _previous: &StateVector<D>,
        rng: &mut FilterRng,
    ) -> StateVector<D> {
        let mut x = *current;
        for i in 0..D {
            let e: Real = StandardNormal.sample(rng);
            x[i] += self.sigma[i] * self.scale * e;
        }
        x
    }
}

/// What one annealed frame did, beyond the common [`StepReport`].
#[derive(Debug, Clone, PartialEq)]
pub struct AnnealingReport<const D: usize> {
    /// The common report (estimate, evaluations = M·N, ...). `effective_sample_size` is the last
    /// layer's.
    pub step: StepReport<D>,
    /// β of each layer.
    pub betas: Vec<Real>,
    /// Survival rate reached by each layer.
    pub survival_rates: Vec<Real>,
}

/// The annealed particle filter.
///
/// The annealed particle filter of Deutscher, Blake & Reid (CVPR 2000).
///
/// Each frame runs `M` layers. Layer `m` (0-based) resamples the set by the previous layer's
/// weights (on layer 0: by the previous frame's final weights), diffuses every particle with
/// Gaussian noise of standard deviation `σ · decay^m` (the base `σ` is the motion model), then
/// weights it by `p(z | x)^β_m`. `β_m` is found by bisection so that the *survival rate*
/// `N_eff / N` equals `α` (0.5 by default), which makes each layer sharpen the weights by the
/// same amount whatever the scale of the likelihood. The estimate is the weighted mean of the
/// last layer.
///
/// With `decay = 1/√2` the noise scales are 1, 0.707, 0.5, 0.354, 0.25, … of the base, as in
/// PARSEC's `bodytrack`. A frame costs `M · N` likelihood evaluations: compare it with a
/// classic PF of `M · N` particles for equal work.
#[derive(Debug, Clone)]
pub struct AnnealedParticleFilter<const D: usize> {
    config: FilterConfig,
    annealing: AnnealingConfig,
    space: StateSpace<D>,
    base_sigma: StateVector<D>,
    set: ParticleSet<D>,
    step_index: u64,
    next: Vec<StateVector<D>>,
    log_lik: Vec<Real>,
    scratch_w: Vec<Real>,
    indices: Vec<usize>,
}

impl<const D: usize> AnnealedParticleFilter<D> {
    /// An APF with `config.particles` particles started from a Gaussian cloud around `mean`
    /// (per-DOF `init_sigma`), diffusing with `base_sigma` on its first layer.
    pub fn around(
        config: FilterConfig,
        annealing: AnnealingConfig,
        space: StateSpace<D>,
        base_sigma: StateVector<D>,
        mean: &StateVector<D>,
        init_sigma: &StateVector<D>,
    ) -> Result<Self> {
        config.validate()?;
        annealing.validate()?;
        let initial = gaussian_cloud(mean, init_sigma, config.particles, &space, config.seed);
        Ok(Self {
            config,
            annealing,
            space,
            base_sigma,
            set: ParticleSet::uniform(initial),
            step_index: 0,
            next: Vec::new(),
            log_lik: Vec::new(),
            scratch_w: Vec::new(),
            indices: Vec::new(),
        })
    }

    /// The particles after the last layer (weighted by its weights).
    pub fn particles(&self) -> &ParticleSet<D> {
        &self.set
    }

    /// The state space.
    pub fn space(&self) -> &StateSpace<D> {
        &self.space
    }

    /// The current weighted-mean estimate.
    pub fn estimate(&self) -> StateVector<D> {
        self.set
            .mean(&self.space)
            .unwrap_or_else(|| self.set.states[0])
    }

    /// Replaces every particle by a fresh cloud around `mean`.
    pub fn reinitialize(&mut self, mean: &StateVector<D>, sigma: &StateVector<D>) {
        let seed = self.config.seed ^ crate::rng::splitmix64(self.step_index);
        let initial = gaussian_cloud(mean, sigma, self.config.particles, &self.space, seed);
        self.set = ParticleSet::uniform(initial);
    }

    /// One frame: `M` layers of resample, diffuse, weight with an annealed likelihood.
    pub fn step<L: Likelihood<D>>(
        &mut self,
        likelihood: &L,
        observation: &L::Observation,
    ) -> AnnealingReport<D> {
        let n = self.set.len();
        let layers = self.annealing.layers;
        let parallel = self.config.parallel;
        let mut betas = Vec::with_capacity(layers);
        let mut survival_rates = Vec::with_capacity(layers);
        let mut degenerate = false;
        let mut log_mean_likelihood = Real::NEG_INFINITY;
        let mut scale = 1.0;
        for layer in 0..layers {
            self.step_index += 1;
            // Resample by the previous layer's (or frame's) weights.
            self.indices.resize(n, 0);
            let mut rng = stream_rng(self.config.seed, self.step_index, RESAMPLING_STREAM);
            if self
                .config
                .scheme
                .resample_into(&self.set.weights, &mut rng, &mut self.indices)
                .is_ok()
            {
                self.set.select(&self.indices, &mut self.next);
            }
            let noise = LayerNoise {
                sigma: &self.base_sigma,
                scale,
            };
            propose_all(
                &noise,
                &self.space,
                &self.set.states,
                &self.set.previous,
                &mut self.next,
                self.config.seed,
                self.step_index,
                parallel,
            );
            if layer == 0 {
                std::mem::swap(&mut self.set.previous, &mut self.set.states);
            }
            std::mem::swap(&mut self.set.states, &mut self.next);
            evaluate_log_likelihoods(
                likelihood,
                observation,
                &self.set.states,
                &mut self.log_lik,
                parallel,
            );
            let (beta, survival) = anneal_beta(
                &self.log_lik,
                self.annealing.survival_rate,
                self.annealing.beta_max,
                &mut self.scratch_w,
            );
            betas.push(beta);
            survival_rates.push(survival);
            for (lw, &ll) in self.set.log_weights.iter_mut().zip(&self.log_lik) {
                *lw = if ll.is_nan() {
                    Real::NEG_INFINITY
                } else {
                    beta * ll
                };
            }
            let norm = normalize_log_weights(&mut self.set.log_weights, &mut self.set.weights);
            degenerate = norm.degenerate;
            if layer == 0 {
                // log mean of the un-annealed likelihood over the predicted set.
                let max = self
                    .log_lik
                    .iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(Real::NEG_INFINITY, Real::max);
                if max.is_finite() {
                    let s: Real = self
                        .log_lik
                        .iter()
                        .map(|&v| if v.is_finite() { (v - max).exp() } else { 0.0 })
                        .sum();
                    log_mean_likelihood = max + (s / n as Real).ln();
                }
            }
            scale *= self.annealing.noise_decay;
        }
        let estimate = self.estimate();
        AnnealingReport {
            step: StepReport {
                estimate,
                effective_sample_size: effective_sample_size(&self.set.weights),
                resampled: true,
                log_mean_likelihood,
                degenerate,
                likelihood_evaluations: n * layers,
            },
            betas,
            survival_rates,
        }
    }
}
