//! The image likelihood of §4.3: edge and silhouette sum-squared differences (eqs. 14–16).
//!
//! For a body state, each cylinder is projected into each camera:
//! - points sampled every `edge_step_px` along its two occluding contours are looked up in the
//!   smoothed edge map `p_e` (bilinear): `SSD_e = mean (1 − p_e)²` (eq. 14);
//! - points sampled on a grid of `silhouette_step_px` inside its projection (on the cylinder's
//!   axial plane facing the camera) are looked up in the foreground mask (nearest pixel):
//!   `SSD_s = mean (1 − p_s)²` (eq. 15);
//! - optionally, `uncovered_weight` times the share of foreground sample pixels that no
//!   projected segment covers, so that a model that shrinks into the silhouette is not favoured.
//!
//! Only the ends of each contour line and the corners of each axial plane are projected; the
//! samples are spaced evenly between them in the undistorted image (then distorted when the
//! lens is), in `f32`. The spacing follows the segment's length in pixels at its nearer end. A
//! segment with a contour end or corner at or behind the camera plane counts all its samples
//! as misses.
//!
//! `log w = −scale · Σ_cameras (SSD_e + SSD_s [+ uncovered]) [− Σ_cameras extent] [− body
//! priors]` (eq. 16 with a temperature; the extent term and the body priors are the optional
//! terms below); the APF anneals it further with its own β.
//!
//! # Floor contact
//!
//! One camera sees the body's distance only through its size in the image, which the image
//! terms barely feel: on the built-in `walk` (camera 0, 5–7 m away, scale 40), shifting the
//! true pose 20 cm along the line of sight lowers the log-likelihood by 0.6–2.4, turning it by
//! 10° by 2–8. A person who walks, runs or stands has a foot on the floor, and the
//! floor is the format's ground plane `z = 0`; so, optionally ([`GroundParams`]), a soft prior
//! on the height `h` of the lower ankle above it joins the weight:
//! `ground = weight · ½ ((h − h₀)/σ)²` with `h₀` the body's standing ankle height
//! ([`ecpf_core::BodyShape::ankle_height_m`]) and `σ` = `sigma_below_m` under it (sinking into
//! the floor) or `sigma_above_m` over it (the float phase of running, a step up). Seen from
//! above, a shift along the line of sight moves the feet up or down, so the prior pins the
//! depth that the images leave loose. Points that fall outside the image read `p = 0`, so a
//! body that leaves the image is penalised rather than ignored. Self-occlusion is not modelled
//! by default (as in the paper and in PARSEC's bodytrack; see "Self-occlusion" below).
//!
//! The same prior keeps the leg on the floor nearly straight, as it is when a person stands,
//! walks or runs: `stance = weight · ½ (max(0, e₀ − e)/σ_leg)²`, with `e` the pelvis's height
//! above the lower ankle and `e₀` the standing leg's (the rest pose's,
//! [`ecpf_core::BodyModel::rest_joints`]); `σ_leg` is [`GroundParams::leg_sigma_m`]. One view
//! cannot tell a leg swung in the image plane from one swung towards or away from the camera
//! by the same foreshortening, and the readings that tilt the legs out of the image plane more
//! than the truth shorten them vertically: on the built-in `walk` the per-frame estimates put
//! the pelvis 2.2 cm nearer the lower ankle than the truth's 0.80 m (the standing leg's is
//! 0.83 m). On the nine held-apart takes the term took the sum of EC-PF's mean errors from
//! 1 463 / 1 488 / 1 485 mm to 1 425 / 1 401 / 1 401 mm (particle seeds 0 / 1 / 2). Neither
//! term is an image term: each is counted once, not per camera.
//!
//! # Hanging upper arms
//!
//! The arm is the other limb one view leaves loose in depth, and the readings raise it: on
//! `walk` the estimates held the upper arms 34° from the vertical on average against the
//! truth's 14°. Optionally ([`PostureParams`]), a prior on each upper arm's angle `θ` from
//! straight down joins the weight: `posture = weight · Σ ½ (θ/σ)²`, with `σ`
//! [`PostureParams::upper_arm_sigma_rad`] (29° by default, loose enough for the arm swing of
//! running). It assumes a person walking, running or standing with the arms down; turn it off
//! for footage of arms held up. On the nine held-apart takes it took the sum of mean errors
//! from 1 425 / 1 401 / 1 401 to 1 378 / 1 390 / 1 389 mm (particle seeds 0 / 1 / 2), and walk
//! from 205 / 208 / 193 to 186 / 184 / 185 mm; the forearms (bent 90° when running) are left
//! free: the same prior on them too cost jog 17 mm (σ 0.5 rad) and 42 mm (0.3 rad). Like the
//! floor prior it is counted once, not per camera.
//!
//! # Facing the travel
//!
//! The third loose part of one view is the body's heading: on `walk` 149 of 480 estimates
//! faced more than 30° away from the truth, and those frames carried most of the error (mean
//! 260 mm against 158 mm for the frames within 15°). A person who walks or runs faces the way
//! they go, and the direction of travel on the floor is what one view measures well: the
//! pelvis moves across the image precisely, and tens of centimetres of travel outweigh its
//! depth noise. So, optionally ([`HeadingParams`]), the tracker tells the likelihood the
//! direction the pelvis has been travelling ([`ImageLikelihood::set_travel_on_ground`]; see
//! [`crate::TravelConfig`]) and a von Mises prior on the facing
//! ([`ecpf_core::facing_on_ground`]) joins the weight: `heading = weight · (1 − cos Δ)/σ²`,
//! about `weight · ½ (Δ/σ)²` for a small angle `Δ` between the facing and the travel, with
//! `σ` [`HeadingParams::sigma_rad`] (17° by default, the pelvis's own swing in a stride plus
//! the travel's noise). Without travel (standing, the first steps, a lost track) the term is
//! 0. It assumes a subject who does not walk sideways or backwards: turn `travel` off in the
//! tracker's settings for one who does. On the nine held-apart takes it took the sum of
//! EC-PF's mean errors from 1 385 / 1 393 to 1 325 / 1 342 mm (particle seeds 0 / 1); σ
//! 0.2 rad gave 1 323, 0.5 rad 1 380. Counted once, not per camera.
//!
//! # Natural joint angles
//!
//! What one view leaves loose is each limb's depth, and the image terms cannot tell the
//! readings apart: on `walk` (scale 40), climbing the likelihood from EC-PF's estimates (134 mm
//! from the truth) and from the truth ends 0.6 and 1.3 above the truth's log-likelihood, 131
//! and 28 mm from it, so two poses 100 mm apart fit the frame within one unit. The poses the
//! readings drift to are ones people rarely take, though: a thigh swung out to the side, the
//! legs not in opposition, the trunk leant towards the camera. Optionally ([`JointPriorParams`]), a Gaussian over the pelvis's lean
//! and the 19 joint angles ([`ecpf_core::JointAnglePrior`], given with
//! [`ImageLikelihood::set_joint_prior`]) joins the weight: `joint = weight · ½ d²`, with `d²` the
//! pose's squared Mahalanobis distance from the Gaussian's mean; [`JointPriorParams::floor_rad`]
//! widens every angle's spread so that poses outside the training set stay reachable. The
//! tracker learns it from the exemplar set's poses ([`crate::Tracker::new`]), for EC-PF only. It
//! assumes motion like the training set's (walking, running, turning, stopping); turn it off
//! for other motion. On the nine held-apart takes it took the sum of EC-PF's mean errors from
//! 1 071 / 1 080 to 1 054 / 1 040 mm (particle seeds 0 / 1), and `walk` from 134 to 124 mm (92
//! to 81 mm with the pelvises aligned); the running take `jog 1` lost 5–20 mm of it. With the
//! joint angles alone (no lean) the sums were 1 043 / 1 046; a floor of 0.1 rad gave 1 077
//! (seed 0) and 0.05 rad 146 mm on `walk`, a weight of 0.3 (floor 0.1) 1 057 / 1 058. Counted
//! once, not per camera.
//!
//! # Silhouette extent
//!
//! The silhouette term counts the model's samples that fall off the mask, and the uncovered
//! term the share of the mask the model leaves bare; a model a few per cent too small or too
//! far barely moves either (a share of the samples along the outline). Where the silhouette
//! ends is measured to a pixel, though, and on a body of known size its height in the image is
//! its distance: at 5.5 m, 10 cm along the line of sight moves the top and the bottom of a
//! standing body by 2 px each. So, optionally ([`ExtentParams`]), each camera compares the four
//! sides of the body's projection (the outermost rows and columns of its cylinders' end caps)
//! with those of the mask ([`SilhouetteExtent`]): `extent = weight · Σ ½ min((Δ/σ)², max_z²)`
//! over top, bottom, left and right, with `Δ` the side's miss in pixels and `σ`
//! [`ExtentParams::sigma_px`]. A side of the mask on the image border may be cut off, so the model
//! is charged there only for stopping short of it; `max_z` bounds what a wrong side costs (a
//! shadow under the feet, a limb lost in a real mask). On the built-in `walk` at the truth
//! (weight 1), 10 cm nearer costs 1.3 and 10 cm further 0.5, where the other image terms
//! together gain 0.1 and lose 0.8; the rendered mask's sides lie within 0.3 px of the
//! cylinders' on average, its top 1.1 px below theirs. An image term, it counts per camera.
//! The tracker judges a lost track by the SSDs alone
//! ([`ImageLikelihood::penalty_besides_ssd`]): counted there, the term's few units
//! re-initialised seven tracks of the nine held-apart takes that had held without it. On those
//! takes weight 0.3 (`max_z` 6) took the sum of EC-PF's mean errors from 1 046 / 1 037 /
//! 1 018 to 980 / 1 017 / 1 009 mm (particle seeds 0 / 1 / 2, still counted in the lost test),
//! and `walk` from 120 to 113 mm (pelvis depth 87 to 83 mm); `max_z` 3 gave 990 / 1 034 /
//! 1 014, weight 0.15 gave 1 019, 0.5 1 013 and 1 1 002 (seed 0), and weight 3 155 mm on
//! `walk`: the sharper the term, the harder it pulls a wrongly posed body to the right size.
//!
//! # Self-occlusion
//!
//! Eq. (14) samples every cylinder's two contours, also where a nearer cylinder hides them: a
//! far leg's outline behind the near leg, the torso's behind a swinging arm. There the image
//! shows the nearer cylinder's inside, with no edge, so the samples read misses whichever
//! limb is in front. Optionally ([`LikelihoodParams::self_occlusion`]), an edge sample is left
//! out when it falls within another cylinder's projected side band (between its contours; the
//! flat end caps are ignored) and that cylinder's near surface there is nearer the camera than
//! the sample; `SSD_e` is then the mean over the samples left. The silhouette terms are
//! unchanged (the union of the cylinders casts the same outline). Each sample is tested
//! against the other nine cylinders' bounding boxes first. On the nine held-apart takes EC-PF's
//! mean errors summed to 898 / 913 / 944 mm against 955 / 955 / 934 (particle seeds 0 / 1 /
//! 2), and on `walk --every 4` the posture (pelvises aligned) was 60 mm against 71 (116 mm
//! against 118 in all); but on `walk` itself the distance drifted further (the pelvis 85 mm
//! off along the line of sight against 78), for 111 / 112 / 112 mm against 106 / 108 / 109,
//! and 105 against 102 mm through the drop, at 10–15 % fewer frames a second. So it is off in
//! the tracker's defaults too. The four-camera APF (100 particles, 5 layers) went from 161 to
//! 157 mm.

use ecpf_core::{
    BodyModel, BodyState, Camera, Joint, JointAnglePrior, Likelihood, Pt2, Pt3, Real, Segment,
    Vec3, dof,
};
use image::GrayImage;

use crate::edges::EdgeMap;
use crate::error::{Result, VisionError};
use crate::raster::{Cylinder, body_cylinders, contour_lines};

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
    /// edge term (off, as in the paper; see the module docs).
    pub self_occlusion: bool,
}

/// The silhouette-extent term of the likelihood (see the module docs): the four sides of the
/// body's projection against the mask's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExtentParams {
    /// Weight of the term (0 turns it off).
    pub weight: Real,
    /// Spread of each side of the projected body about the silhouette's, px.
    pub sigma_px: Real,
    /// Largest standardised miss `|Δ|/σ` a side is charged for: a side further off costs as
    /// much as one this far (a shadow or a lost limb in a real mask moves a side by tens of
    /// pixels).
    pub max_z: Real,
}

impl Default for ExtentParams {
    /// Weight 0.3 (the tracker's), 2 px, capped at 6 σ.
    fn default() -> Self {
        Self {
            weight: 0.3,
            sigma_px: 2.0,
            max_z: 6.0,
        }
    }
}

impl ExtentParams {
    /// The penalty `weight · Σ ½ min((Δ/σ)², max_z²)` over the four sides of the projected
    /// body `model` against the silhouette's `observed`. A side of the silhouette that touches
    /// the image border is charged only when the model's falls inside it.
    pub fn penalty(&self, model: &PixelExtent, observed: &SilhouetteExtent) -> Real {
        let e = &observed.extent;
        let sides = [
            (model.top - e.top, observed.clipped[0], -1.0),
            (model.bottom - e.bottom, observed.clipped[1], 1.0),
            (model.left - e.left, observed.clipped[2], -1.0),
            (model.right - e.right, observed.clipped[3], 1.0),
        ];
        let cap = self.max_z * self.max_z;
        let sum: Real = sides
            .into_iter()
            .map(|(d, clipped, outwards)| {
                // A clipped side: the body may reach past the border, not stop short of it.
                let d = if clipped { (-d * outwards).max(0.0) } else { d };
                let z = d / self.sigma_px;
                0.5 * (z * z).min(cap)
            })
            .sum();
        self.weight * sum
    }
}

/// The sides of a region in the image, px (pixel centres at integers, so a region that fills
/// row 0 has `top = −0.5`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelExtent {
    /// Upper edge (smallest y).
    pub top: Real,
    /// Lower edge (largest y).
    pub bottom: Real,
    /// Left edge (smallest x).
    pub left: Real,
    /// Right edge (largest x).
    pub right: Real,
}

impl PixelExtent {
    /// The extent of no point: every side infinitely far inside, so the first
    /// [`PixelExtent::include`] sets them all.
    pub const EMPTY: Self = Self {
        top: Real::INFINITY,
        bottom: Real::NEG_INFINITY,
        left: Real::INFINITY,
        right: Real::NEG_INFINITY,
    };

    /// Widens the extent to hold the point `(x, y)`.
    pub fn include(&mut self, x: Real, y: Real) {
        self.top = self.top.min(y);
        self.bottom = self.bottom.max(y);
        self.left = self.left.min(x);
        self.right = self.right.max(x);
    }
}

/// The extent of a foreground mask: its outermost foreground rows and columns. A speck of
/// noise moves a side as far as it lies; masks from the background model are cleaned of specks
/// ([`crate::clean_mask_into`]), and [`ExtentParams::max_z`] bounds what a wrong side costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SilhouetteExtent {
    /// The sides, px.
    pub extent: PixelExtent,
    /// Whether each side (top, bottom, left, right) lies on the image border, where the
    /// silhouette may be cut off.
    pub clipped: [bool; 4],
}

impl SilhouetteExtent {
    /// The extent of the pixels of `mask` above 0; `None` when it has none.
    pub fn of(mask: &GrayImage) -> Option<Self> {
        let (w, h) = (mask.width() as usize, mask.height() as usize);
        // Whether each row and each column holds a foreground pixel.
        let mut rows = vec![false; h];
        let mut cols = vec![false; w];
        for (i, row) in mask.as_raw().chunks_exact(w.max(1)).enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if v > 0 {
                    rows[i] = true;
                    cols[j] = true;
                }
            }
        }
        let (top, bottom) = (
            rows.iter().position(|&r| r)?,
            rows.iter().rposition(|&r| r)?,
        );
        let (left, right) = (
            cols.iter().position(|&c| c)?,
            cols.iter().rposition(|&c| c)?,
        );
        Some(Self {
            extent: PixelExtent {
                top: top as Real - 0.5,
                bottom: bottom as Real + 0.5,
                left: left as Real - 0.5,
                right: right as Real + 0.5,
            },
            clipped: [top == 0, bottom + 1 == h, left == 0, right + 1 == w],
        })
    }
}

/// The joint-angle prior of the likelihood (see the module docs): its weight and the spread
/// added to the learned covariance. The Gaussian itself is learned from poses and given with
/// [`ImageLikelihood::set_joint_prior`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct JointPriorParams {
    /// Weight of the term (0 turns it off).
    pub weight: Real,
    /// Spread added to every joint angle's learned spread, rad
    /// ([`ecpf_core::JointAnglePrior::fit`]'s `floor_rad`).
    pub floor_rad: Real,
}

impl Default for JointPriorParams {
    /// Weight 1, a floor of 0.2 rad on every angle's spread.
    fn default() -> Self {
        Self {
            weight: 1.0,
            floor_rad: 0.2,
        }
    }
}

impl JointPriorParams {
    /// The penalty `weight · ½ d²` of a pose at squared Mahalanobis distance `d²`.
    pub fn penalty(&self, mahalanobis_squared: Real) -> Real {
        self.weight * 0.5 * mahalanobis_squared
    }
}

/// The facing-the-travel prior of the likelihood (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HeadingParams {
    /// Weight of the term (0 turns it off).
    pub weight: Real,
    /// Spread of the facing about the direction of travel, rad.
    pub sigma_rad: Real,
}

impl Default for HeadingParams {
    /// Weight 1, a spread of 0.3 rad.
    fn default() -> Self {
        Self {
            weight: 1.0,
            sigma_rad: 0.3,
        }
    }
}

impl HeadingParams {
    /// The penalty `weight · (1 − cos Δ)/σ²` of a body facing `facing` (a unit vector on the
    /// floor) while travelling along `travel` (a unit vector, `cos Δ` their dot product).
    pub fn penalty(&self, facing: ecpf_core::Vec2, travel: ecpf_core::Vec2) -> Real {
        let cos = facing.dot(&travel).clamp(-1.0, 1.0);
        self.weight * (1.0 - cos) / (self.sigma_rad * self.sigma_rad)
    }
}

/// The hanging-arm prior of the likelihood (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PostureParams {
    /// Weight of the term (0 turns it off, e.g. for a subject with the arms up).
    pub weight: Real,
    /// Spread of each upper arm's angle from straight down, rad.
    pub upper_arm_sigma_rad: Real,
}

impl Default for PostureParams {
    /// Weight 1, a spread of 0.5 rad.
    fn default() -> Self {
        Self {
            weight: 1.0,
            upper_arm_sigma_rad: 0.5,
        }
    }
}

impl PostureParams {
    /// The penalty `weight · ½ (θ/σ)²` of an upper arm at `angle_rad` from straight down.
    pub fn upper_arm_penalty(&self, angle_rad: Real) -> Real {
        let z = angle_rad / self.upper_arm_sigma_rad;
        self.weight * 0.5 * z * z
    }
}

/// The floor-contact prior of the likelihood (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundParams {
    /// Weight of the term (0 turns it off, e.g. for footage whose floor is not at `z = 0`).
    pub weight: Real,
    /// Spread of the lower ankle's height under its standing height, m.
    pub sigma_below_m: Real,
    /// Spread of the lower ankle's height over its standing height, m.
    pub sigma_above_m: Real,
    /// Spread of the pelvis's height above the lower ankle under the standing leg's, m (the
    /// stance term; see the module docs).
    pub leg_sigma_m: Real,
}

impl Default for GroundParams {
    /// Weight 1, 3 cm below and 6 cm above the standing height, 3 cm on the stance.
    fn default() -> Self {
        Self {
            weight: 1.0,
            sigma_below_m: 0.03,
            sigma_above_m: 0.06,
            leg_sigma_m: 0.03,
        }
    }
}

impl GroundParams {
    /// The penalty `weight · ½ ((h − h₀)/σ)²` for the lower ankle at `ankle_height_m` with the
    /// standing height `standing_m`.
    pub fn penalty(&self, ankle_height_m: Real, standing_m: Real) -> Real {
        let d = ankle_height_m - standing_m;
        let sigma = if d < 0.0 {
            self.sigma_below_m
        } else {
            self.sigma_above_m
        };
        self.weight * 0.5 * (d / sigma) * (d / sigma)
    }

    /// The stance penalty `weight · ½ (max(0, e₀ − e)/σ_leg)²` for the pelvis at
    /// `extension_m` above the lower ankle, with the standing leg's `standing_m`.
    pub fn stance_penalty(&self, extension_m: Real, standing_m: Real) -> Real {
        let shortfall = (standing_m - extension_m).max(0.0) / self.leg_sigma_m;
        self.weight * 0.5 * shortfall * shortfall
    }
}

impl Default for LikelihoodParams {
    /// The tracker's likelihood: the paper's two SSDs plus the uncovered foreground, every
    /// prior and the extent term at their defaults, scale 40. Why each is on, and what it was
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

/// One camera's observation of a frame.
#[derive(Debug, Clone)]
pub struct ViewObservation {
    /// The smoothed edge map `p_e`.
    pub edges: EdgeMap,
    /// The foreground mask (0 = background, > 0 = person), or `None` when the frame has no
    /// silhouette (the silhouette and uncovered terms are then skipped for this camera). The
    /// uncovered term's samples are taken from it by [`ViewObservation::new`]: build a new
    /// observation for another mask.
    pub foreground: Option<GrayImage>,
    /// Foreground pixels sampled on a regular grid, for the uncovered term.
    grid: SampleGrid,
    /// The foreground's extent, for the extent term.
    extent: Option<SilhouetteExtent>,
}

/// Foreground samples on the grid `(j · step, i · step)`: which cells are foreground, their
/// bounding box in cells, and their indices.
#[derive(Debug, Clone, Default)]
struct SampleGrid {
    step: u32,
    cols: usize,
    rows: usize,
    foreground: Vec<bool>,
    /// Inclusive cell bounds `[col0, col1] × [row0, row1]` of the foreground cells.
    bounds: (usize, usize, usize, usize),
    cells: Vec<u32>,
}

impl ViewObservation {
    /// An observation from an edge map and an optional mask of the same size. Foreground
    /// samples for the uncovered term are taken on a grid of `sample_step_px`.
    pub fn new(edges: EdgeMap, foreground: Option<GrayImage>, sample_step_px: u32) -> Result<Self> {
        let mut grid = SampleGrid::default();
        if let Some(mask) = &foreground {
            if (mask.width() as usize, mask.height() as usize) != (edges.width(), edges.height()) {
                return Err(VisionError::DimensionMismatch {
                    what: "foreground mask",
                    expected: format!("{}x{} (the edge map)", edges.width(), edges.height()),
                    got: format!("{}x{}", mask.width(), mask.height()),
                });
            }
            let step = sample_step_px.max(1);
            grid.step = step;
            grid.cols = mask.width().div_ceil(step) as usize;
            grid.rows = mask.height().div_ceil(step) as usize;
            grid.foreground = vec![false; grid.cols * grid.rows];
            let (mut c0, mut c1, mut r0, mut r1) = (usize::MAX, 0, usize::MAX, 0);
            for (i, y) in (0..mask.height()).step_by(step as usize).enumerate() {
                for (j, x) in (0..mask.width()).step_by(step as usize).enumerate() {
                    if mask.get_pixel(x, y)[0] > 0 {
                        let cell = i * grid.cols + j;
                        grid.foreground[cell] = true;
                        grid.cells.push(cell as u32);
                        (c0, c1, r0, r1) = (c0.min(j), c1.max(j), r0.min(i), r1.max(i));
                    }
                }
            }
            grid.bounds = (c0, c1, r0, r1);
        }
        let extent = foreground.as_ref().and_then(SilhouetteExtent::of);
        Ok(Self {
            edges,
            foreground,
            grid,
            extent,
        })
    }

    /// The extent of the foreground, `None` without a mask or with an empty one.
    pub fn silhouette_extent(&self) -> Option<&SilhouetteExtent> {
        self.extent.as_ref()
    }

    /// The foreground pixels sampled for the uncovered term, in row order.
    pub fn foreground_samples(&self) -> impl Iterator<Item = Pt2> + '_ {
        let (step, cols) = (self.grid.step as usize, self.grid.cols.max(1));
        self.grid.cells.iter().map(move |&cell| {
            let cell = cell as usize;
            Pt2::new(
                ((cell % cols) * step) as Real,
                ((cell / cols) * step) as Real,
            )
        })
    }
}

/// The terms of the likelihood for one state, summed over cameras (for inspection and tests).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LikelihoodTerms {
    /// `Σ SSD_e` over cameras.
    pub edge: Real,
    /// `Σ SSD_s` over cameras.
    pub silhouette: Real,
    /// `Σ` uncovered share over cameras.
    pub uncovered: Real,
    /// The silhouette-extent penalty summed over cameras, weighted (0 when
    /// [`ExtentParams::weight`] is 0).
    pub extent: Real,
    /// The floor-contact penalty, weighted (0 when [`GroundParams::weight`] is 0).
    pub ground: Real,
    /// The stance-leg penalty, weighted (0 when [`GroundParams::weight`] is 0).
    pub stance: Real,
    /// The hanging-arm penalty, weighted (0 when [`PostureParams::weight`] is 0).
    pub posture: Real,
    /// The facing-the-travel penalty, weighted (0 when [`HeadingParams::weight`] is 0 or no
    /// travel is set).
    pub heading: Real,
    /// The joint-angle penalty, weighted (0 when [`JointPriorParams::weight`] is 0 or no
    /// prior is set).
    pub joint: Real,
}

impl LikelihoodTerms {
    /// The body terms (floor, stance, arms, heading) summed, already weighted.
    fn body_sum(&self) -> Real {
        self.ground + self.stance + self.posture + self.heading + self.joint
    }

    /// Eq. (16)'s part: `−scale · (w_e SSD_e + w_s SSD_s + w_u uncovered)` with `params`'
    /// scale and weights; how well the images fit, on the scale of
    /// [`crate::TrackerConfig::lost_log_likelihood`].
    pub fn ssd_log_likelihood(&self, params: &LikelihoodParams) -> Real {
        -params.scale
            * (params.edge_weight * self.edge
                + params.silhouette_weight * self.silhouette
                + params.uncovered_weight * self.uncovered)
    }

    /// What the log-likelihood subtracts besides [`LikelihoodTerms::ssd_log_likelihood`]: the
    /// silhouette-extent term and the body priors.
    pub fn penalty_besides_ssd(&self) -> Real {
        self.extent + self.body_sum()
    }

    /// The log-likelihood these terms give with `params`' scale and weights:
    /// [`LikelihoodTerms::ssd_log_likelihood`] less [`LikelihoodTerms::penalty_besides_ssd`].
    pub fn log_likelihood(&self, params: &LikelihoodParams) -> Real {
        self.ssd_log_likelihood(params) - self.penalty_besides_ssd()
    }
}

/// The §4.3 likelihood over one or more calibrated cameras. It implements
/// [`ecpf_core::Likelihood`] with the observation `[ViewObservation]`, one per camera in the
/// same order.
#[derive(Debug, Clone)]
pub struct ImageLikelihood {
    model: BodyModel,
    cameras: Vec<Camera>,
    params: LikelihoodParams,
    /// The model's standing ankle height, m (the floor prior's `h₀`).
    standing_ankle_m: Real,
    /// The pelvis's height above the ankles in the rest pose, m (the stance term's `e₀`).
    standing_leg_m: Real,
    /// The unit direction of the body's travel on the floor this frame (the heading prior's).
    travel_on_ground: Option<ecpf_core::Vec2>,
    /// The learned joint-angle Gaussian (the joint prior's).
    joint_prior: Option<JointAnglePrior>,
}

/// A projected cylinder in one camera, for the uncovered-foreground test: a 2D capsule, px.
#[derive(Debug, Clone, Copy, Default)]
struct Capsule {
    a: [f32; 2],
    b: [f32; 2],
    radius_px: f32,
}

impl Capsule {
    /// Marks in `covered` the foreground cells of `grid` inside the capsule, scanning only
    /// the cells of its bounding box.
    fn cover(&self, grid: &SampleGrid, covered: &mut [bool]) {
        let step = grid.step as f32;
        let r = self.radius_px;
        let (c0, c1, r0, r1) = grid.bounds;
        let lo = |v: f32, min: usize| ((v / step).ceil().max(0.0) as usize).max(min);
        let hi = |v: f32, max: usize| {
            if v < 0.0 {
                None
            } else {
                Some(((v / step).floor() as usize).min(max))
            }
        };
        let (Some(j1), Some(i1)) = (
            hi(self.a[0].max(self.b[0]) + r, c1),
            hi(self.a[1].max(self.b[1]) + r, r1),
        ) else {
            return;
        };
        let j0 = lo(self.a[0].min(self.b[0]) - r, c0);
        let i0 = lo(self.a[1].min(self.b[1]) - r, r0);
        let ab = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1];
        let inv_len2 = if len2 > 0.0 { 1.0 / len2 } else { 0.0 };
        let r2 = r * r;
        for i in i0..=i1 {
            let y = i as f32 * step - self.a[1];
            let row = i * grid.cols;
            for j in j0..=j1 {
                let cell = row + j;
                if !grid.foreground[cell] || covered[cell] {
                    continue;
                }
                let x = j as f32 * step - self.a[0];
                let t = ((x * ab[0] + y * ab[1]) * inv_len2).clamp(0.0, 1.0);
                let (dx, dy) = (x - ab[0] * t, y - ab[1] * t);
                if dx * dx + dy * dy <= r2 {
                    covered[cell] = true;
                }
            }
        }
    }
}

/// Reusable buffers of one likelihood evaluation (the uncovered term's coverage grid).
#[derive(Debug, Clone, Default)]
pub struct LikelihoodScratch {
    covered: Vec<bool>,
}

impl ImageLikelihood {
    /// A likelihood for `cameras` (at least one) with `params`.
    pub fn new(model: BodyModel, cameras: Vec<Camera>, params: LikelihoodParams) -> Result<Self> {
        params.validate()?;
        if cameras.is_empty() {
            return Err(VisionError::Empty { what: "cameras" });
        }
        let rest = model.rest_joints();
        let lowest_ankle = rest[Joint::LAnkle.index()]
            .z
            .min(rest[Joint::RAnkle.index()].z);
        Ok(Self {
            standing_ankle_m: model.shape().ankle_height_m(),
            standing_leg_m: rest[Joint::Pelvis.index()].z - lowest_ankle,
            model,
            cameras,
            params,
            travel_on_ground: None,
            joint_prior: None,
        })
    }

    /// The cameras.
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// The settings.
    pub fn params(&self) -> &LikelihoodParams {
        &self.params
    }

    /// The body model.
    pub fn model(&self) -> &BodyModel {
        &self.model
    }

    /// Sets the direction the body has been travelling on the floor (world x, y), which the
    /// heading prior compares the facing with, for the frames to come; `None` (the default)
    /// leaves the prior out. A direction that is not a finite, non-zero vector counts as
    /// `None`; any other is normalised.
    pub fn set_travel_on_ground(&mut self, travel: Option<ecpf_core::Vec2>) {
        self.travel_on_ground = travel
            .filter(|t| t.iter().all(|v| v.is_finite()))
            .and_then(|t| t.try_normalize(1e-9));
    }

    /// Sets the joint-angle Gaussian that the joint prior measures poses against
    /// ([`JointPriorParams`]); `None` (the default) leaves the prior out.
    pub fn set_joint_prior(&mut self, prior: Option<JointAnglePrior>) {
        self.joint_prior = prior;
    }

    /// The joint-angle Gaussian set by [`ImageLikelihood::set_joint_prior`].
    pub fn joint_prior(&self) -> Option<&JointAnglePrior> {
        self.joint_prior.as_ref()
    }

    /// The direction of travel set by [`ImageLikelihood::set_travel_on_ground`].
    pub fn travel_on_ground(&self) -> Option<ecpf_core::Vec2> {
        self.travel_on_ground
    }

    /// The three terms for `state` on `views` (one per camera; extra views are ignored,
    /// missing ones skip their camera).
    pub fn terms(&self, state: &BodyState, views: &[ViewObservation]) -> LikelihoodTerms {
        self.terms_with(state, views, &mut LikelihoodScratch::default())
    }

    /// [`ImageLikelihood::terms`] with reusable buffers.
    pub fn terms_with(
        &self,
        state: &BodyState,
        views: &[ViewObservation],
        scratch: &mut LikelihoodScratch,
    ) -> LikelihoodTerms {
        let cylinders = body_cylinders(&self.model, state);
        let mut terms = self.body_terms(state, &cylinders);
        for (camera, view) in self.cameras.iter().zip(views) {
            let t = self.camera_terms(camera, &cylinders, view, scratch);
            terms.edge += t.edge;
            terms.silhouette += t.silhouette;
            terms.uncovered += t.uncovered;
            terms.extent += t.extent;
        }
        terms
    }

    /// The terms about the body alone, not the images (the floor, stance, arm and heading priors),
    /// weighted and summed: what [`Likelihood::log_likelihood`] subtracts besides the image
    /// terms. The tracker leaves it out when it judges whether the images still fit.
    pub fn body_penalty(&self, state: &BodyState) -> Real {
        self.body_terms(state, &body_cylinders(&self.model, state))
            .body_sum()
    }

    /// What [`Likelihood::log_likelihood`] subtracts from `state`'s weight on `views` besides
    /// eq. (16)'s scaled SSDs (edge, silhouette, uncovered): the body priors and the
    /// silhouette-extent term. The tracker leaves it out when it judges whether the images
    /// still fit, so that its threshold ([`crate::TrackerConfig::lost_log_likelihood`]) reads
    /// on the SSDs' scale whichever optional terms are on. With the extent term on it projects
    /// the body into every view (one evaluation's work); with it off only the body priors.
    pub fn penalty_besides_ssd(&self, state: &BodyState, views: &[ViewObservation]) -> Real {
        if self.params.extent.weight == 0.0 {
            return self.body_penalty(state);
        }
        self.terms(state, views).penalty_besides_ssd()
    }

    fn body_terms(&self, state: &BodyState, cylinders: &[Cylinder]) -> LikelihoodTerms {
        let mut terms = LikelihoodTerms::default();
        if self.params.ground.weight > 0.0 {
            let ankle = |s: Segment| cylinders[s.index()].end_in_world.z;
            let lower = ankle(Segment::LCalf).min(ankle(Segment::RCalf));
            terms.ground = self.params.ground.penalty(lower, self.standing_ankle_m);
            terms.stance = self
                .params
                .ground
                .stance_penalty(state[dof::ROOT_Z] - lower, self.standing_leg_m);
        }
        if let (true, Some(travel)) = (self.params.heading.weight > 0.0, self.travel_on_ground) {
            terms.heading = self
                .params
                .heading
                .penalty(ecpf_core::facing_on_ground(state), travel);
        }
        if let (true, Some(prior)) = (self.params.joint_prior.weight > 0.0, &self.joint_prior) {
            terms.joint = self
                .params
                .joint_prior
                .penalty(prior.mahalanobis_squared(state));
        }
        if self.params.posture.weight > 0.0 {
            for arm in [Segment::LUpperArm, Segment::RUpperArm] {
                let c = &cylinders[arm.index()];
                let along = c.end_in_world - c.start_in_world;
                let down = (-along.z / along.norm()).clamp(-1.0, 1.0);
                if down.is_finite() {
                    terms.posture += self.params.posture.upper_arm_penalty(down.acos());
                }
            }
        }
        terms
    }

    fn camera_terms(
        &self,
        camera: &Camera,
        cylinders: &[Cylinder],
        view: &ViewObservation,
        scratch: &mut LikelihoodScratch,
    ) -> LikelihoodTerms {
        let p = &self.params;
        let center = camera.center_in_world();
        let f = camera.intrinsics().fx.max(camera.intrinsics().fy);
        let pinhole = Pinhole::of(camera);
        let mut sums = SampleSums::default();
        let mut capsules = [Capsule::default(); ecpf_core::SEGMENT_COUNT];
        let mut capsule_count = 0;
        let mask = view.foreground.as_ref();
        let observed_extent = view.extent.as_ref().filter(|_| p.extent.weight > 0.0);
        let mut model_extent = PixelExtent::EMPTY;
        let uncovered_term =
            mask.is_some() && p.uncovered_weight > 0.0 && !view.grid.cells.is_empty();
        let mut occluders = [Occluder::default(); ecpf_core::SEGMENT_COUNT];
        if p.self_occlusion {
            for (o, cylinder) in occluders.iter_mut().zip(cylinders) {
                *o = Occluder::of(camera, cylinder);
            }
        }
        for (index, cylinder) in cylinders.iter().enumerate() {
            let Some(lines) = contour_lines(cylinder, &center) else {
                continue;
            };
            let a_cam = camera.to_camera(&cylinder.start_in_world);
            let b_cam = camera.to_camera(&cylinder.end_in_world);
            let depth = a_cam.z.min(b_cam.z);
            if depth <= 1e-3 {
                // Behind or at the camera: every sample is unobservable.
                sums.edge_n += 2;
                sums.sil_n += 1;
                continue;
            }
            let length_px = f * cylinder.length_m() / depth;
            let n_edge =
                ((length_px / p.edge_step_px).ceil() as usize).clamp(2, p.max_samples_per_segment);
            let radius_px = f * cylinder.radius_m / depth;
            let across: Vec3 =
                camera.camera_from_world().rotation * (lines.across * cylinder.radius_m);
            let (n_along, n_across) = if mask.is_some() {
                (
                    ((length_px / p.silhouette_step_px).ceil() as usize)
                        .clamp(1, p.max_samples_per_segment),
                    ((2.0 * radius_px / p.silhouette_step_px).ceil() as usize).clamp(1, 8),
                )
            } else {
                (0, 0)
            };
            // Samples are spaced evenly in the undistorted image: along each projected contour
            // line, and on a grid over the projected axial plane facing the camera (corners
            // at the axis ends ± the width direction).
            let ends = [
                camera.to_camera(&lines.first.0),
                camera.to_camera(&lines.first.1),
                camera.to_camera(&lines.second.0),
                camera.to_camera(&lines.second.1),
                a_cam - across,
                a_cam + across,
                b_cam - across,
                b_cam + across,
            ];
            if let (true, Some(a_px), Some(b_px)) = (
                uncovered_term,
                camera.project_camera_point(&a_cam),
                camera.project_camera_point(&b_cam),
            ) && capsule_count < capsules.len()
            {
                capsules[capsule_count] = Capsule {
                    a: [a_px.x as f32, a_px.y as f32],
                    b: [b_px.x as f32, b_px.y as f32],
                    radius_px: radius_px as f32,
                };
                capsule_count += 1;
            }
            // The contour lines' depths, for the self-occlusion test.
            let line_depths = [
                [ends[0].z as f32, ends[1].z as f32],
                [ends[2].z as f32, ends[3].z as f32],
            ];
            let Some(ends) = pinhole.normalise_all(&ends) else {
                // A contour end or plane corner at or behind the camera plane while the axis
                // is in front (a segment reaching past the camera): all of its samples count
                // as misses.
                sums.edge_n += 2 * n_edge;
                sums.sil_n += n_along * n_across;
                continue;
            };
            if observed_extent.is_some() {
                extend_by_caps(
                    &mut model_extent,
                    &pinhole,
                    &a_cam,
                    &b_cam,
                    cylinder.radius_m,
                );
            }
            let lines = [(ends[0], ends[1]), (ends[2], ends[3])];
            for ((a, b), z) in lines.into_iter().zip(line_depths) {
                let step = [(b[0] - a[0]) / n_edge as f32, (b[1] - a[1]) / n_edge as f32];
                let z_step = (z[1] - z[0]) / n_edge as f32;
                for k in 0..n_edge {
                    let t = k as f32 + 0.5;
                    let u = [a[0] + step[0] * t, a[1] + step[1] * t];
                    if p.self_occlusion && hidden(&occluders, index, u, z[0] + z_step * t) {
                        continue;
                    }
                    let (x, y) = pinhole.pixel(u[0], u[1]);
                    let miss = 1.0 - view.edges.sample(x, y);
                    sums.edge += miss * miss;
                    sums.edge_n += 1;
                }
            }
            if let Some(mask) = mask {
                let [a0, a1, b0, b1] = [ends[4], ends[5], ends[6], ends[7]];
                for i in 0..n_along {
                    let s = (i as f32 + 0.5) / n_along as f32;
                    let lo = [a0[0] + (b0[0] - a0[0]) * s, a0[1] + (b0[1] - a0[1]) * s];
                    let hi = [a1[0] + (b1[0] - a1[0]) * s, a1[1] + (b1[1] - a1[1]) * s];
                    for j in 0..n_across {
                        let c = (j as f32 + 0.5) / n_across as f32;
                        let (x, y) =
                            pinhole.pixel(lo[0] + (hi[0] - lo[0]) * c, lo[1] + (hi[1] - lo[1]) * c);
                        sums.sil_miss += u32::from(!mask_is_set(mask, x, y));
                    }
                }
                sums.sil_n += n_along * n_across;
            }
        }
        let mut terms = LikelihoodTerms {
            extent: observed_extent.map_or(0.0, |observed| {
                if model_extent.top.is_finite() {
                    p.extent
                        .penalty(&pinhole.undistorted_to_pixels(model_extent), observed)
                } else {
                    // Nothing of the body projects: every side misses by the most charged.
                    p.extent.weight * 2.0 * p.extent.max_z * p.extent.max_z
                }
            }),
            edge: if sums.edge_n > 0 {
                Real::from(sums.edge) / sums.edge_n as Real
            } else {
                1.0
            },
            ..LikelihoodTerms::default()
        };
        if mask.is_some() {
            // A silhouette sample is 0 or 1, so (1 − p_s)² is 1 exactly on a miss.
            terms.silhouette = if sums.sil_n > 0 {
                Real::from(sums.sil_miss) / sums.sil_n as Real
            } else {
                1.0
            };
            if uncovered_term {
                let grid = &view.grid;
                scratch.covered.clear();
                scratch.covered.resize(grid.foreground.len(), false);
                for c in &capsules[..capsule_count] {
                    c.cover(grid, &mut scratch.covered);
                }
                let uncovered = grid
                    .cells
                    .iter()
                    .filter(|&&cell| !scratch.covered[cell as usize])
                    .count();
                terms.uncovered = uncovered as Real / view.grid.cells.len() as Real;
            }
        }
        terms
    }
}

/// Widens `extent` to the projections of the two end caps of a cylinder of `radius_m` between
/// `a_cam` and `b_cam` (camera frame, both in front of the camera): each cap circle's
/// extremes across the rows and the columns, taken at its centre's depth (the circle's own
/// depth changes the projection by a share `radius / depth` of its size). Through a distorting
/// lens the extremes are mapped to pixels point by point; without one `extent` stays in
/// normalised image coordinates, for [`Pinhole::undistorted_to_pixels`] to map once.
fn extend_by_caps(
    extent: &mut PixelExtent,
    pinhole: &Pinhole,
    a_cam: &Pt3,
    b_cam: &Pt3,
    radius_m: Real,
) {
    let Some(axis) = (b_cam - a_cam).try_normalize(1e-12) else {
        return;
    };
    // The circle perpendicular to the axis reaches `r·sqrt(1 − axis_y²)` along y.
    let reach_x = radius_m * (1.0 - axis.x * axis.x).max(0.0).sqrt();
    let reach_y = radius_m * (1.0 - axis.y * axis.y).max(0.0).sqrt();
    for c in [a_cam, b_cam] {
        let inv_z = 1.0 / c.z;
        let (x, y) = (c.x * inv_z, c.y * inv_z);
        let (dx, dy) = (reach_x * inv_z, reach_y * inv_z);
        for (u, v) in [(x, y - dy), (x, y + dy), (x - dx, y), (x + dx, y)] {
            if pinhole.distortion.is_none() {
                extent.include(u, v);
            } else {
                let (px, py) = pinhole.pixel(u as f32, v as f32);
                extent.include(Real::from(px), Real::from(py));
            }
        }
    }
}

/// A cylinder seen from one camera, for the self-occlusion test of edge samples: its axis
/// ends in normalised image coordinates with their depths, its radius, and its projected side
/// band's bounding box. `valid` is false for a cylinder with an end at or behind the camera
/// plane (it hides nothing).
#[derive(Debug, Clone, Copy, Default)]
struct Occluder {
    valid: bool,
    a: [f32; 2],
    b: [f32; 2],
    /// Depths of the axis ends, m.
    za: f32,
    zb: f32,
    radius_m: f32,
    /// The radius in normalised image units at each end.
    ra: f32,
    rb: f32,
    /// Bounding box of the side band, normalised image units.
    lo: [f32; 2],
    hi: [f32; 2],
}

impl Occluder {
    fn of(camera: &Camera, cylinder: &Cylinder) -> Self {
        let a = camera.to_camera(&cylinder.start_in_world);
        let b = camera.to_camera(&cylinder.end_in_world);
        if !(a.z > ecpf_core::MIN_DEPTH_M && b.z > ecpf_core::MIN_DEPTH_M) {
            return Self::default();
        }
        let r = cylinder.radius_m as f32;
        let (za, zb) = (a.z as f32, b.z as f32);
        let pa = [a.x as f32 / za, a.y as f32 / za];
        let pb = [b.x as f32 / zb, b.y as f32 / zb];
        let (ra, rb) = (r / za, r / zb);
        let reach = ra.max(rb);
        Self {
            valid: true,
            a: pa,
            b: pb,
            za,
            zb,
            radius_m: r,
            ra,
            rb,
            lo: [pa[0].min(pb[0]) - reach, pa[1].min(pb[1]) - reach],
            hi: [pa[0].max(pb[0]) + reach, pa[1].max(pb[1]) + reach],
        }
    }

    /// Whether the point `u` (normalised image coordinates) at depth `z` lies behind this
    /// cylinder's near surface: `u` falls in the band between the projected contours (the
    /// flat end caps are left out), and the surface there, at the axis's depth less the
    /// radius's share `sqrt(1 − (d/r)²)` at distance `d` from the projected axis, is nearer.
    #[inline]
    fn hides(&self, u: [f32; 2], z: f32) -> bool {
        if !self.valid
            || u[0] < self.lo[0]
            || u[1] < self.lo[1]
            || u[0] > self.hi[0]
            || u[1] > self.hi[1]
        {
            return false;
        }
        let ab = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        let len2 = ab[0] * ab[0] + ab[1] * ab[1];
        if len2 <= 0.0 {
            return false;
        }
        let ap = [u[0] - self.a[0], u[1] - self.a[1]];
        let t = (ap[0] * ab[0] + ap[1] * ab[1]) / len2;
        if !(0.0..=1.0).contains(&t) {
            return false;
        }
        let (dx, dy) = (ap[0] - ab[0] * t, ap[1] - ab[1] * t);
        let r = self.ra + (self.rb - self.ra) * t;
        let q = (dx * dx + dy * dy) / (r * r);
        q < 1.0 && self.za + (self.zb - self.za) * t - self.radius_m * (1.0 - q).sqrt() < z
    }
}

/// Whether a cylinder other than the `own` one hides the point `u` at depth `z`.
#[inline]
fn hidden(occluders: &[Occluder], own: usize, u: [f32; 2], z: f32) -> bool {
    occluders
        .iter()
        .enumerate()
        .any(|(k, o)| k != own && o.hides(u, z))
}

/// Running sums of one camera's samples.
#[derive(Debug, Default)]
struct SampleSums {
    edge: f32,
    edge_n: usize,
    sil_miss: u32,
    sil_n: usize,
}

/// A camera's projection from normalised image coordinates to pixels, in `f32` for the
/// sampling loops.
#[derive(Debug, Clone, Copy)]
struct Pinhole {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    /// The lens distortion, when it is not zero.
    distortion: Option<ecpf_core::Distortion>,
}

impl Pinhole {
    fn of(camera: &Camera) -> Self {
        let k = camera.intrinsics();
        let d = camera.distortion();
        Self {
            fx: k.fx as f32,
            fy: k.fy as f32,
            cx: k.cx as f32,
            cy: k.cy as f32,
            distortion: (!d.is_zero()).then_some(*d),
        }
    }

    /// Normalised image coordinates `(X/Z, Y/Z)` of camera-frame points, or `None` if one is
    /// not in front of the camera.
    #[inline]
    fn normalise_all<const N: usize>(&self, points: &[Pt3; N]) -> Option<[[f32; 2]; N]> {
        let mut out = [[0.0f32; 2]; N];
        for (o, p) in out.iter_mut().zip(points) {
            if p.z.is_nan() || p.z <= ecpf_core::MIN_DEPTH_M {
                return None;
            }
            *o = [(p.x / p.z) as f32, (p.y / p.z) as f32];
        }
        Some(out)
    }

    /// An extent gathered in normalised image coordinates by [`extend_by_caps`] for a lens
    /// without distortion, in pixels (the map is affine and increasing, so the sides stay
    /// sides); through a distorting lens it is in pixels already and is returned as it is.
    fn undistorted_to_pixels(&self, e: PixelExtent) -> PixelExtent {
        if self.distortion.is_some() {
            return e;
        }
        let (fx, fy, cx, cy) = (
            Real::from(self.fx),
            Real::from(self.fy),
            Real::from(self.cx),
            Real::from(self.cy),
        );
        PixelExtent {
            top: fy * e.top + cy,
            bottom: fy * e.bottom + cy,
            left: fx * e.left + cx,
            right: fx * e.right + cx,
        }
    }

    /// The pixel of normalised image coordinates (distorted when the lens is).
    #[inline]
    fn pixel(&self, x: f32, y: f32) -> (f32, f32) {
        let (x, y) = match &self.distortion {
            None => (x, y),
            Some(d) => {
                let (xd, yd) = d.distort(Real::from(x), Real::from(y));
                (xd as f32, yd as f32)
            }
        };
        (self.fx * x + self.cx, self.fy * y + self.cy)
    }
}

/// Whether the mask is set at the pixel nearest to `(x, y)` (pixel centres at integers, so the
/// image spans `[-0.5, size - 0.5)`); false outside the image and for NaN.
#[inline]
fn mask_is_set(mask: &GrayImage, x: f32, y: f32) -> bool {
    let (xr, yr) = (x + 0.5, y + 0.5);
    if !(xr >= 0.0 && yr >= 0.0 && xr < mask.width() as f32 && yr < mask.height() as f32) {
        return false;
    }
    let i = yr as usize * mask.width() as usize + xr as usize;
    mask.as_raw().get(i).is_some_and(|&v| v > 0)
}

impl Likelihood<{ ecpf_core::STATE_DIM }> for ImageLikelihood {
    type Observation = [ViewObservation];
    type Scratch = LikelihoodScratch;

    fn log_likelihood(
        &self,
        state: &BodyState,
        views: &[ViewObservation],
        scratch: &mut LikelihoodScratch,
    ) -> Real {
        self.terms_with(state, views, scratch)
            .log_likelihood(&self.params)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cylinder_hides_what_lies_behind_its_side_band_only() {
        // A cylinder of radius 0.1 m along the camera's x axis, 5 m in front of it.
        let camera = Camera::new(
            "c",
            640,
            480,
            ecpf_core::Intrinsics {
                fx: 500.0,
                fy: 500.0,
                cx: 320.0,
                cy: 240.0,
            },
            ecpf_core::Distortion::default(),
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0, 0.0, 0.0],
        )
        .unwrap();
        let bar = Occluder::of(
            &camera,
            &Cylinder {
                start_in_world: Pt3::new(-0.5, 0.0, 5.0),
                end_in_world: Pt3::new(0.5, 0.0, 5.0),
                radius_m: 0.1,
            },
        );
        // On the axis the near surface is at 4.9 m.
        assert!(bar.hides([0.0, 0.0], 5.5));
        assert!(bar.hides([0.0, 0.0], 4.91));
        assert!(!bar.hides([0.0, 0.0], 4.89));
        // Half the radius off the axis (0.01 in normalised units) the surface is at
        // 5 − 0.1·√0.75 ≈ 4.913 m.
        assert!(bar.hides([0.05, 0.01], 4.92));
        assert!(!bar.hides([0.05, 0.01], 4.91));
        // Outside the band across, or beyond the flat ends along, nothing is hidden.
        assert!(!bar.hides([0.0, 0.021], 9.0));
        assert!(!bar.hides([0.11, 0.0], 9.0));
        // A cylinder reaching behind the camera hides nothing; nor does a point's own one.
        let through = Occluder::of(
            &camera,
            &Cylinder {
                start_in_world: Pt3::new(0.0, 0.0, -1.0),
                end_in_world: Pt3::new(0.0, 0.0, 3.0),
                radius_m: 0.1,
            },
        );
        assert!(!through.hides([0.0, 0.0], 9.0));
        assert!(hidden(&[through, bar], 0, [0.0, 0.0], 5.5));
        assert!(!hidden(&[through, bar], 1, [0.0, 0.0], 5.5));
    }
}
