//! [`LikelihoodParams`]: every setting of the likelihood, the tracker's defaults, the paper's
//! configuration ([`LikelihoodParams::paper`]) and the checks, naming each field as the config
//! file does.

use ecpf_core::Real;

use super::{ExtentParams, GroundParams, HeadingParams, JointPriorParams, PostureParams};
use crate::error::{Result, VisionError};

/// Settings of the §4.3 likelihood.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LikelihoodParams {
    /// Spacing of edge samples along each contour, px (bodytrack: 5).
    pub edge_step_px: Real,
    /// Spacing of the silhouette sample grid inside each cylinder, px (bodytrack: 10).
    pub silhouette_step_px: Real,
    /// Weight of the edge term.
    pub edge_weight: Real,
    /// Weight of the silhouette term.
    pub silhouette_weight: Real,
    /// Weight of the uncovered-foreground term (0 turns it off, as in the paper).
    pub uncovered_weight: Real,
    /// Multiplies the summed SSDs: `log w = −scale · Σ`. 1 is eq. (16) as printed; the default
    /// 40 keeps a cloud of 500 particles from collapsing onto one (see `docs/EXPERIMENTS.md`).
    pub scale: Real,
    /// Upper bound on samples per segment and term, so near or huge cylinders stay cheap.
    pub max_samples_per_segment: usize,
    /// The floor-contact prior (the paper has none; [`LikelihoodParams::paper`] turns it off).
    pub ground: GroundParams,
    /// The hanging-arm prior (the paper has none; [`LikelihoodParams::paper`] turns it off).
    pub posture: PostureParams,
    /// The prior that the body faces its travel (the paper has none; [`LikelihoodParams::paper`] turns it off).
    pub heading: HeadingParams,
    /// The prior on the joint angles learned from example poses (the paper has none;
    /// [`LikelihoodParams::paper`] turns it off).
    pub joint_prior: JointPriorParams,
    /// The silhouette-extent term (the paper has none; [`LikelihoodParams::paper`] turns it
    /// off).
    pub extent: ExtentParams,
    /// Whether an edge sample that another cylinder hides from the camera is left out of the
    /// edge term (off, as in the paper; see the likelihood module's docs).
    pub self_occlusion: bool,
}
impl Default for LikelihoodParams {
    /// The tracker's likelihood: the paper's two SSDs plus the uncovered foreground and every
    /// prior at their defaults, the extent term off, scale 40. Why each is on, and what it was
    /// measured to give, is in `docs/EXPERIMENTS.md`.
    fn default() -> Self {
        Self {
            edge_step_px: 5.0,
            silhouette_step_px: 8.0,
            edge_weight: 1.0,
            silhouette_weight: 1.0,
            uncovered_weight: 1.0,
            scale: 40.0,
            max_samples_per_segment: 64,
            ground: GroundParams::default(),
            posture: PostureParams::default(),
            heading: HeadingParams::default(),
            joint_prior: JointPriorParams::default(),
            extent: ExtentParams::default(),
            self_occlusion: false,
        }
    }
}

impl LikelihoodParams {
    /// The paper's likelihood (§4.3, eqs. 14–16 as printed): the edge and silhouette SSDs with
    /// scale 1, and nothing else.
    pub fn paper() -> Self {
        let off = 0.0;
        Self {
            uncovered_weight: off,
            scale: 1.0,
            ground: GroundParams {
                weight: off,
                ..GroundParams::default()
            },
            posture: PostureParams {
                weight: off,
                ..PostureParams::default()
            },
            heading: HeadingParams {
                weight: off,
                ..HeadingParams::default()
            },
            joint_prior: JointPriorParams {
                weight: off,
                ..JointPriorParams::default()
            },
            extent: ExtentParams {
                weight: off,
                ..ExtentParams::default()
            },
            ..Self::default()
        }
    }
}

impl LikelihoodParams {
    /// Checks the settings; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("edge_step_px", self.edge_step_px),
            ("silhouette_step_px", self.silhouette_step_px),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v >= 0.5) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: v.to_string(),
                    expected: "a finite spacing of at least 0.5 px",
                });
            }
        }
        let non_negative = [
            ("edge_weight", self.edge_weight),
            ("silhouette_weight", self.silhouette_weight),
            ("uncovered_weight", self.uncovered_weight),
            ("scale", self.scale),
            ("ground.weight", self.ground.weight),
            ("posture.weight", self.posture.weight),
            ("heading.weight", self.heading.weight),
            ("joint_prior.weight", self.joint_prior.weight),
            ("extent.weight", self.extent.weight),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: v.to_string(),
                    expected: "a finite, non-negative number",
                });
            }
        }
        for (name, v) in [
            ("ground.sigma_below_m", self.ground.sigma_below_m),
            ("ground.sigma_above_m", self.ground.sigma_above_m),
            ("ground.leg_sigma_m", self.ground.leg_sigma_m),
            (
                "posture.upper_arm_sigma_rad",
                self.posture.upper_arm_sigma_rad,
            ),
            ("heading.sigma_rad", self.heading.sigma_rad),
            ("joint_prior.floor_rad", self.joint_prior.floor_rad),
            ("extent.sigma_px", self.extent.sigma_px),
            ("extent.max_z", self.extent.max_z),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(VisionError::InvalidParameter {
                    name,
                    value: v.to_string(),
                    expected: "a finite spread > 0 (m or rad)",
                });
            }
        }
        if self.max_samples_per_segment < 2 {
            return Err(VisionError::InvalidParameter {
                name: "max_samples_per_segment",
                value: self.max_samples_per_segment.to_string(),
                expected: "at least 2",
            });
        }
        Ok(())
    }
}
