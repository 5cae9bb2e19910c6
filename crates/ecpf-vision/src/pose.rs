//! From a frame to `x̂_matched,t` (§4.2): shape features, the best exemplar, its joints
//! transferred to the frame, Taylor lifting with the exemplar's relative-depth labels, and IK
//! to the 25-DOF state. Also renders exemplars from known poses with the same feature
//! pipeline, so that frames and exemplars are described alike.
//!
//! # The scale
//!
//! Taylor lifting needs the scale `s = 1/Z`. Three estimates are made:
//!
//! - `s_shape` from the size of the matched shape: the thin-plate spline's affine magnification
//!   times the exemplar's pixels per metre, divided by the frame camera's focal length (the
//!   silhouette-size check), and by the ratio of the subject's stature to that of the body the
//!   exemplar shows ([`crate::ExemplarView::stature_m`]: the set's bodies differ by 10 % and
//!   more, and a taller subject looks nearer);
//! - `s_ground` from the floor, when the camera is calibrated to the format's ground plane
//!   `z = 0`: the ankle of the foot on the floor (the matched exemplar pose's lower ankle) is
//!   where its viewing ray meets the ankle's standing height, the other where its ray meets
//!   that height plus the pose's own rise of that foot (weighted less, but both count in
//!   double support), and the pelvis lies nearer or deeper by the exemplar pose's own
//!   pelvis-to-ankle depth offset;
//! - `s_perp` from the perpendicular torso/shoulder and torso/hip bones (§4.2.2).
//!
//! `s_ground` (with its contact height read from the frames, see below) is used when it exists and
//! agrees with `s_shape` within [`GROUND_AGREEMENT`]: the floor fixes the distance to a few
//! centimetres per pixel of ankle position, while a few per cent of error in the shape's size is
//! tens of centimetres at 6 m. Otherwise `s_perp` is used when it agrees with `s_shape` within
//! [`SCALE_AGREEMENT`], and `s_shape` when it does not, since the perpendicularity constraint is
//! ill-conditioned when the torso points at the camera or the transferred joints are noisy. On the
//! held-apart walk seed 2 (120 frames, the estimate alone), putting the floor first took the
//! pelvis's mean error along the line of sight from 413 mm to 104 mm.
//!
//! # The height of the contact
//!
//! The floor cue needs the height over the floor of the image point it cuts. The exemplars are the
//! paper's cylinders, whose legs end at the ankles, and the match carries an exemplar's ankle to
//! the bottom of the frame's leg outline. On a render of such a body that is the ankle; on a person
//! it is the shoe, between the sole and the ankle (on the evaluation suite the transferred lower
//! ankle lands 6–11 px under the true one, `docs/EXPERIMENTS.md`). Cut at the ankle's height, that
//! point puts a person too near; cut at the floor, it puts a cylinder body too far. So the height
//! is read from the frames: each frame's estimate (the reading nearest the prior) gives the height
//! at which its lower transferred ankle's ray meets the depth that the matched shape's size alone
//! gives it ([`PoseEstimate::contact_height_m`]). That reading is noisy frame by frame (a few per
//! cent of scale is tens of centimetres of height) and wrong in flight, but its median over every
//! frame read so far is steady, and the cue cuts there, kept between the floor and the standing
//! ankle height ([`PoseEstimator::contact_cut_height_m`]; the standing height until
//! [`CONTACT_MIN_READINGS`] frames have been read). The median is over the whole take, not a
//! recent window, because the contact's height is the subject's and the footage's, not the
//! moment's: a 150-frame window let a long stop of the built-in `stopgo` (standing poses, whose
//! shape reads farther than the strides the exemplars show) pull the cut to the floor and the
//! body 30 mm farther (take 1: 129.5 against 85.6 mm). On the built-in `walk` the median stays
//! above the standing height, so the cut stays there; on the suite's hops it falls to 0–41 mm
//! (hop-far 272 → 214 mm when it came).
//!
//! # The subject's stature
//!
//! A sequence may not give the subject's measurements (real footage rarely does), and a body of
//! the wrong size is wrong twice: its joints are off even in the right pose, and the likelihood
//! moves it nearer or farther to fit the outline. The floor cue's distance does not depend on
//! the body's size (only on the ankle's height, a few centimetres), while the shape's does: the
//! matched outline is as much larger than the exemplar's as the subject is taller, at the same
//! distance. So each frame's estimate gives a reading of the stature
//! ([`PoseEstimate::stature_reading_m`]): the exemplar body's stature times the shape's scale
//! for that body over the floor's, less the feet ([`ecpf_core::body::ANKLE_HEIGHT_FRACTION`]
//! of it: the exemplars' outlines end at the ankles, a person's at the soles).
//! [`PoseEstimator::with_stature_from_frames`] collects them and
//! [`PoseEstimator::stature_estimate_m`] gives their median over the take so far, after
//! [`STATURE_MIN_READINGS`]; the tracker scales its body to it
//! ([`crate::Tracker::with_stature_from_frames`]). The same relation between the shape's size
//! and the floor's distance cannot also calibrate the contact's height, so in this mode the cue
//! cuts at the standing ankle height. On the evaluation suite (no `body`, Table 2's
//! proportions, `--init gt`) this took the mean from 250.7 to 209 mm, against 207 mm with
//! Table 2 scaled to each subject's true stature, and read every subject's stature within 4 %
//! (`docs/EXPERIMENTS.md`).
//!
//! # Depths and the root
//!
//! Taylor's depth offset of a bone, `±sqrt(l² − p²)`, is the square root of a small
//! difference when the bone lies near the image plane (an upright torso, the neck, a leg in
//! mid-stance): a few pixels of transfer error make it tens of centimetres. Each offset is
//! therefore fused with the matched exemplar's own (its 3D pose seen from its camera) by
//! inverse variance ([`ecpf_core::lift::lift_joints_with_prior`]), with the transfer's
//! [`TRANSFER_SIGMA_PX`] and the exemplar's measured [`EXEMPLAR_BONE_DEPTH_SIGMA_M`]: Taylor
//! decides for foreshortened bones, the exemplar for bones in the image plane. On the
//! held-apart takes this took the sum of mean errors over nine takes from 1 632 to 1 496 mm.
//!
//! The exemplar's pose is carried into the frame whole ([`exemplar_into_frame`]): its lean
//! from the vertical as in the exemplar's world (both worlds have z up), turned about the
//! vertical to keep its heading relative to the viewing ray. The pelvis orientation for IK is
//! that of the carried pose, and so are the depth offsets fused with Taylor's and their labels,
//! seen from the frame's camera. Carrying the pose relative to the ray instead would lean the
//! body by the difference of the two cameras' elevations: on walk that doubled the torso's
//! mean lean (17° against the truth's 8.5°) when the pelvis was carried so, and the depth
//! offsets taken from the exemplar's camera (mostly 15° above the pelvis, against walk's 9°)
//! put the pelvis 7 cm too near.
//!
//! # Front or back
//!
//! One view cannot tell a body from its reflection through the plane at the pelvis facing the
//! camera: a walker seen from the front with the left leg forward casts the outline and edges
//! of one seen from the back with the right leg forward, and the matching cost separates the
//! two by a few per cent at most. So when there is a prior (tracking), every match within the
//! cost tolerance is lifted twice, as matched and as its
//! [`mirror_interpretation`](ecpf_core::lift::mirror_interpretation) (sides renamed, the
//! exemplar's pose and pelvis reflected through the vertical plane facing the camera, so that
//! the reflected body stands as upright as the exemplar's whatever the camera's elevation;
//! with the depths negated instead, the mirrored readings of walk, two thirds of those kept,
//! had their ankles 300 mm too near the camera), and the reading nearer the prior is kept: the body
//! cannot turn round between two frames, so the prior carries the heading the track started
//! with. These readings are the [`PoseEstimator::candidates`]; the estimate is the one nearest
//! the prior, and the tracker instead takes the one its image likelihood prefers. Without a
//! prior (the first frame of a take without an initial pose) the best match is taken as it
//! is.
//!
//! Nearness alone keeps whichever reading the track holds, right or wrong: when the walker
//! turns from a side view (where the two readings nearly coincide) towards the camera, noise
//! decides the branch, and the track then stays on it. So the prior may also carry the
//! direction the body has been travelling on the floor ([`PosePrior::travel_on_ground`]).
//! People walk and run forwards, and the two readings face that way or the opposite way in
//! proportion to how much the travel points along the line of sight: when the cosines of
//! the two readings' facings ([`ecpf_core::facing_on_ground`]) with the travel differ by at
//! least [`TRAVEL_MARGIN`], the reading facing the travel is kept; otherwise (travel across
//! the line of sight, where the readings face alike, or no travel) nearness decides. This
//! assumes forward locomotion; a subject walking backwards should be tracked without it
//! (`travel` off in the tracker's settings).
//!
//! # Rolled cameras
//!
//! The exemplars are rendered by upright cameras, and shape contexts are not invariant to a
//! turn of the image. A camera mounted on its side or upside down (ceiling rigs: PARSEC's
//! bodytrack cameras are rolled by 92–163°) shows the person turned, and its frames would
//! match nothing. The calibration says where the world's vertical points in the image at the
//! silhouette ([`upright_turn_rad`]); when that is more than [`ROLL_TOLERANCE_RAD`] from the
//! image's up, the frame's edge pixels are turned upright before they are sampled
//! ([`crate::shape_features_turned_into`]) and the matched joints are turned back, so
//! everything after the match (the lift, the depths, the floor) works in the camera's own
//! image.

use ecpf_core::lift::{
    DepthPrior, ScaleChoice, depth_orders, lift_joints_with_prior, mirror_interpretation,
};
use ecpf_core::{BodyModel, BodyState, Camera, JOINT_COUNT, Pt2, Pt3, Real, Rot3, Vec2, Vec3};
use image::GrayImage;

use crate::background::cleanup::foreground_bounds;
use crate::error::{Result, VisionError};
use crate::estimate::{
    ExemplarMatch, ExemplarMatcher, FeatureParams, FeatureScratch, ImageTurn, ShapeFeatures,
    shape_features_turned_into,
};
use crate::exemplar::set::Exemplar;

/// Largest ratio between the perpendicular-bone scale and the shape-size scale for which the
/// former is trusted.
pub const SCALE_AGREEMENT: Real = 1.25;

/// Largest ratio between the ground-plane scale and the shape-size scale for which the former
/// replaces the latter.
pub const GROUND_AGREEMENT: Real = 1.2;

/// Height over which an ankle of the matched exemplar's pose, above its lower ankle, counts
/// for less as the foot on the floor in the ground-plane scale (see the module docs), m: its
/// weight falls by a factor `e` per this much. Over the nine held-apart takes 0.01 m gave
/// 1 049 mm and 0.1 m (nearly the mean of both ankles) 1 167 mm, against 1 046 mm.
pub const STANCE_HEIGHT_M: Real = 0.03;

/// The scale from the floor. A foot on the floor has its ankle at `ankle_height_m` over the
/// world's ground plane (the format's z = 0), and the other ankle is as far above that as the
/// matched exemplar's pose has it above its lower ankle (`ankle_height_above_lower_m`); so
/// each transferred ankle's viewing ray, cut at its height, gives that ankle's depth, and the
/// pelvis is nearer or deeper than the ankle by the exemplar's own pelvis-to-ankle depth
/// offset. The lower foot's estimate counts most: each is weighted by
/// `exp(−h / STANCE_HEIGHT_M)`, `h` its height over the pose's lower ankle, so both count in
/// double support. (Cutting a raised foot's ray at the standing height instead, as before,
/// put the pelvis too far, where that ray meets the floor's height: walk 78 / 69 / 66 mm
/// against 67 / 68 / 68 now, particle seeds 0 / 1 / 2, and the nine held-apart takes 869 /
/// 862 / 866 against 863 / 852 / 819. Taking the nearer of the two estimates, earlier still,
/// favoured whichever errs nearer: on walk it put the pelvis 7 cm nearer the camera than the
/// truth on average.) `None` when neither ray descends to the floor in front of the camera.
fn ground_scale(
    joints_px: &[Pt2; JOINT_COUNT],
    relative_depth_m: &[Real; JOINT_COUNT],
    ankle_height_above_lower_m: [Real; 2],
    camera: &Camera,
    ankle_height_m: Real,
) -> Option<Real> {
    use ecpf_core::Joint;
    let center = camera.center_in_world();
    let (sum, weight) = [Joint::LAnkle, Joint::RAnkle]
        .into_iter()
        .zip(ankle_height_above_lower_m)
        .filter_map(|(ankle, above)| {
            let ray = camera.ray_in_world(&joints_px[ankle.index()]);
            if ray.z >= -1e-6 {
                return None;
            }
            let above = above.max(0.0);
            let t = (ankle_height_m + above - center.z) / ray.z;
            let ankle_z = camera.to_camera(&(center + ray * t)).z;
            let w = (-above / STANCE_HEIGHT_M).exp();
            (t > 0.0 && ankle_z > 0.0 && w > 0.0)
                .then(|| (ankle_z - relative_depth_m[ankle.index()], w))
        })
        .fold((0.0, 0.0), |(s, w), (z, wz)| (s + z * wz, w + wz));
    let pelvis_z = sum / weight;
    (weight > 0.0 && pelvis_z > 0.0).then(|| 1.0 / pelvis_z)
}

/// Readings of the contact's height needed before the calibration replaces the body's standing
/// ankle height.
pub const CONTACT_MIN_READINGS: usize = 20;

/// The floor cue's cut height from the frames' contact heights so far: their median kept
/// between the floor and `standing_m` (the body's standing ankle height), or `standing_m` while
/// there are fewer than [`CONTACT_MIN_READINGS`].
fn contact_cut_height(readings: &MillimetreMedian, standing_m: Real) -> Real {
    if readings.len() < CONTACT_MIN_READINGS {
        return standing_m;
    }
    readings
        .median_m()
        .map_or(standing_m, |m| m.clamp(0.0, standing_m.max(0.0)))
}

/// The median of every reading so far, to the millimetre, in constant memory whatever the
/// take's length: a count per millimetre over a range, readings outside it counted at its
/// nearer end (which moves the median only when they are half of them).
#[derive(Debug, Clone)]
struct MillimetreMedian {
    lo_m: Real,
    counts: Vec<u32>,
    len: usize,
}

impl MillimetreMedian {
    /// No reading yet, over `[lo_m, hi_m]`.
    fn new(lo_m: Real, hi_m: Real) -> Self {
        let bins = ((hi_m - lo_m) * 1000.0).ceil().max(1.0) as usize;
        Self {
            lo_m,
            counts: vec![0; bins],
            len: 0,
        }
    }

    /// Adds `value_m`; a value that is not finite is left out.
    fn push(&mut self, value_m: Real) {
        if !value_m.is_finite() {
            return;
        }
        let last = self.counts.len() - 1;
        let bin = ((value_m - self.lo_m) * 1000.0)
            .floor()
            .clamp(0.0, last as Real) as usize;
        self.counts[bin] = self.counts[bin].saturating_add(1);
        self.len += 1;
    }

    /// Readings added.
    fn len(&self) -> usize {
        self.len
    }

    /// Forgets every reading.
    fn clear(&mut self) {
        self.counts.fill(0);
        self.len = 0;
    }

    /// The middle millimetre of the readings (the lower one of an even count), m; `None`
    /// without readings.
    fn median_m(&self) -> Option<Real> {
        let wanted = self.len.div_ceil(2).max(1) as u64;
        let mut seen = 0u64;
        for (bin, &count) in self.counts.iter().enumerate() {
            seen += u64::from(count);
            if seen >= wanted && self.len > 0 {
                return Some(self.lo_m + (bin as Real + 0.5) / 1000.0);
            }
        }
        None
    }
}

/// The range of contact heights [`MillimetreMedian`] counts, m.
const CONTACT_RANGE_M: (Real, Real) = (-1.0, 1.0);

/// Stature readings needed before [`PoseEstimator::stature_estimate_m`] gives one.
pub const STATURE_MIN_READINGS: usize = 20;

/// The statures [`PoseEstimator::stature_estimate_m`] keeps to, m: from a child of about six
/// to the tallest adults.
pub const STATURE_RANGE_M: (Real, Real) = (1.1, 2.1);

/// The height over the floor at which the lower transferred ankle's viewing ray reaches the
/// depth that the scale `s` (`1/Z` of the pelvis) gives that ankle, m: the height the floor cue
/// would have to cut that ray at to agree with `s`. `None` when the pose has no lower ankle
/// in front of the camera.
fn contact_height_for_scale(
    joints_px: &[Pt2; JOINT_COUNT],
    relative_depth_m: &[Real; JOINT_COUNT],
    ankle_height_above_lower_m: [Real; 2],
    camera: &Camera,
    s: Real,
) -> Option<Real> {
    use ecpf_core::Joint;
    let ankle = if ankle_height_above_lower_m[0] <= ankle_height_above_lower_m[1] {
        Joint::LAnkle
    } else {
        Joint::RAnkle
    };
    let ankle_z = 1.0 / s + relative_depth_m[ankle.index()];
    let center = camera.center_in_world();
    let ray = camera.ray_in_world(&joints_px[ankle.index()]);
    let z_per_t = camera.to_camera(&(center + ray)).z;
    (s > 0.0 && ankle_z > 0.0 && z_per_t > 1e-9).then(|| (center + ray * (ankle_z / z_per_t)).z)
}

/// The height of each ankle (left, right) over the lower one in the matched exemplar's pose
/// (its `joints` in its world, z up), m, with the sides renamed when `mirrored`.
fn exemplar_ankles_above_lower_m(joints: &[Pt3; JOINT_COUNT], mirrored: bool) -> [Real; 2] {
    use ecpf_core::Joint;
    let (l, r) = (
        joints[Joint::LAnkle.index()].z,
        joints[Joint::RAnkle.index()].z,
    );
    let (l, r) = if mirrored { (r, l) } else { (l, r) };
    let lower = l.min(r);
    [l - lower, r - lower]
}

/// How a matched exemplar's pose is carried into the frame, as a map of vectors of the
/// exemplar's world into the frame's world: turned about the vertical so that the pose keeps
/// its heading relative to the horizontal direction of the viewing ray through the pelvis, and
/// for the mirror interpretation first reflected through the vertical plane at the pelvis
/// facing the exemplar's camera (with the sides then renamed). Both worlds have z up, so the
/// pose keeps its lean from the vertical, whatever the two cameras' elevations. (Carrying it
/// relative to the ray instead, or negating its depths for the mirror, which reflects it
/// through the plane facing the tilted ray, would lean every upright bone by the difference or
/// twice the elevation: on walk, with most matches seen from 15° above and the frame from
/// 9°, the mirrored readings' ankles landed 300 mm nearer the camera than the truth's.)
/// `None` for a degenerate exemplar record or a vertical ray.
fn exemplar_into_frame(
    exemplar: &Exemplar,
    mirrored: bool,
    pelvis_uv: &Vec2,
    camera: &Camera,
) -> Option<nalgebra::Matrix3<Real>> {
    let world_from_pelvis = ecpf_core::world_from_pelvis(&exemplar.pose);
    let camera_from_pelvis = exemplar.camera_from_pelvis()?.to_rotation_matrix();
    let [rx, ry, rz] = exemplar.pelvis_ray_in_camera;
    let ray_in_exemplar_world =
        world_from_pelvis * camera_from_pelvis.inverse() * Vec3::new(rx, ry, rz);
    let horizontal = |v: Vec3| Vec3::new(v.x, v.y, 0.0).try_normalize(1e-9);
    let ray_exemplar = horizontal(ray_in_exemplar_world)?;
    let ray_frame = horizontal(
        camera.camera_from_world().rotation.inverse() * Vec3::new(pelvis_uv.x, pelvis_uv.y, 1.0),
    )?;
    let turn = ray_exemplar
        .cross(&ray_frame)
        .z
        .atan2(ray_exemplar.dot(&ray_frame));
    let turn = *Rot3::from_axis_angle(&Vec3::z_axis(), turn).matrix();
    Some(if mirrored {
        turn * (nalgebra::Matrix3::identity() - 2.0 * ray_exemplar * ray_exemplar.transpose())
    } else {
        turn
    })
}

/// Depth of each joint from the pelvis along the frame camera's optical axis, m, in the
/// matched exemplar's 3D pose (its `joints` in its world, with the subject's proportions)
/// carried into the frame by `into_frame` ([`exemplar_into_frame`]; with the sides renamed when `mirrored`).
/// The ground-plane scale takes the pelvis-to-ankle offset from here rather than from
/// Taylor's lift: Taylor's offsets are square roots of small differences for bones near the
/// image plane, which a few pixels of transfer error turn into tens of centimetres, while the
/// exemplar's are those of a whole pose close to the frame's.
fn exemplar_relative_depth_m(
    joints: &[Pt3; JOINT_COUNT],
    mirrored: bool,
    into_frame: &nalgebra::Matrix3<Real>,
    camera: &Camera,
) -> [Real; JOINT_COUNT] {
    let camera_from_frame_world = camera.camera_from_world().rotation;
    let depth = joints.map(|j| (camera_from_frame_world * (into_frame * (j - joints[0]))).z);
    if mirrored {
        ecpf_core::Joint::ALL.map(|j| depth[j.mirrored().index()])
    } else {
        depth
    }
}

/// Standard deviation of a transferred joint's image position, px: the transfer's measured
/// error on rendered frames of held-apart poses is 6–8 px at the ankles and pelvis.
pub const TRANSFER_SIGMA_PX: Real = 6.0;

/// Standard deviation of a bone's depth offset in the matched exemplar's pose from the
/// frame's, m: measured as 4.6 cm RMS over 2 100 bones of rendered frames of held-apart takes
/// (walk, jog and turn, seed 2, every 8th frame, the reading nearer the truth).
pub const EXEMPLAR_BONE_DEPTH_SIGMA_M: Real = 0.05;

/// Matches whose cost is within this fraction above the best compete on nearness to the prior.
pub const DEFAULT_PRIOR_COST_TOLERANCE: Real = 0.15;

/// The least difference between the cosines of a reading's and its mirror's facing with the
/// travel direction for the travel to choose between them (see the module docs): 0.5 is
/// reached when the travel is about 30° off the image plane.
pub const TRAVEL_MARGIN: Real = 0.5;

/// The exemplars are rendered by upright cameras. When the world's vertical, at the person in
/// the frame, points more than this far from the image's up (a camera mounted on its side or
/// upside down), the frame's features are turned upright before matching and the matched
/// joints turned back, rad (10°). Upright cameras tilt the vertical by a few degrees towards
/// the image's edges (perspective), which the exemplars' own views cover.
pub const ROLL_TOLERANCE_RAD: Real = std::f64::consts::PI / 18.0;

/// The angle that turns the image direction of the world's vertical (+z) at `pixel` of
/// `camera` to the image's up (−y), in `(−π, π]` (+x towards +y positive); 0 where the
/// vertical has no direction in the image (looking straight down or up).
pub fn upright_turn_rad(camera: &Camera, pixel: &Pt2) -> Real {
    let (u, v) = camera.undistort_pixel(pixel);
    let up_in_camera = camera.camera_from_world().rotation * Vec3::z();
    let k = camera.intrinsics();
    // The derivative of the projection along the vertical, whatever the depth on the ray.
    let up_px = Vec2::new(
        k.fx * (up_in_camera.x - u * up_in_camera.z),
        k.fy * (up_in_camera.y - v * up_in_camera.z),
    );
    if up_px.norm() < 1e-9 {
        return 0.0;
    }
    ecpf_core::wrap_angle(-std::f64::consts::FRAC_PI_2 - up_px.y.atan2(up_px.x))
}

/// What is known of the pose before a frame is estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosePrior {
    /// The prediction of the pose in this frame (usually the last estimate).
    pub state: BodyState,
    /// The unit direction the pelvis has been moving on the floor (world x, y), when it has
    /// moved far enough to tell.
    pub travel_on_ground: Option<Vec2>,
}

impl From<BodyState> for PosePrior {
    fn from(state: BodyState) -> Self {
        Self {
            state,
            travel_on_ground: None,
        }
    }
}

/// Mean distance between the joints of two states after moving the second so the pelvises
/// coincide, m: how different two postures (and headings) are, whatever their positions.
pub fn root_aligned_distance(model: &BodyModel, a: &BodyState, b: &BodyState) -> Real {
    let ja = model.forward_kinematics(a).joints_in_world;
    let jb = model.forward_kinematics(b).joints_in_world;
    ecpf_core::root_aligned_joint_error_mm(&jb, &ja) / 1000.0
}

/// The exemplar pose of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseEstimate {
    /// `x̂_matched,t`: the state whose joints best fit the lifted joints.
    pub state: BodyState,
    /// The lifted joints in the world, m.
    pub joints_in_world: [Pt3; JOINT_COUNT],
    /// The exemplar match it came from.
    pub matched: ExemplarMatch,
    /// Whether the estimate is the match's mirror interpretation (see the module docs)
    /// rather than the match as it is.
    pub mirrored: bool,
    /// The scale used for lifting, normalised units per metre (`1/Z`).
    pub scale: Real,
    /// The height over the floor at which the lower transferred ankle's ray meets the depth
    /// that the matched shape's size gives it, m (see the module docs, "The height of the
    /// contact"); `None` without a floor cue or a shape scale.
    pub contact_height_m: Option<Real>,
    /// The subject's stature that the matched shape's size implies at the floor cue's
    /// distance, m (see the module docs, "The subject's stature"); `None` without a floor cue.
    pub stature_reading_m: Option<Real>,
}

/// Computes `x̂_matched,t` for frames of one camera.
#[derive(Debug, Clone)]
pub struct PoseEstimator {
    matcher: ExemplarMatcher,
    model: BodyModel,
    features: FeatureParams,
    scratch: FeatureScratch,
    frame: ShapeFeatures,
    candidates: Vec<ExemplarMatch>,
    lifted: Vec<PoseEstimate>,
    prior_cost_tolerance: Real,
    ground_ankle_height_m: Option<Real>,
    /// Every contact height read so far.
    contact_readings: MillimetreMedian,
    /// The height the floor cue cuts the lower ankle's ray at this frame.
    cut_height_m: Option<Real>,
    calibrate_contact: bool,
    /// Every stature reading so far, when the stature is read from the frames.
    stature_readings: Option<MillimetreMedian>,
}

impl PoseEstimator {
    /// An estimator with `matcher`'s exemplars, for a subject of `model`'s shape. The feature
    /// settings must be those the exemplars were rendered with; their shape-context settings
    /// are taken from the exemplar set.
    pub fn new(matcher: ExemplarMatcher, model: BodyModel, features: FeatureParams) -> Self {
        let features = FeatureParams {
            shape_context: *matcher.set().params(),
            ..features
        };
        let ankle_height_m = model.shape().ankle_height_m();
        Self {
            matcher,
            model,
            features,
            scratch: FeatureScratch::default(),
            frame: ShapeFeatures::default(),
            candidates: Vec::new(),
            lifted: Vec::new(),
            prior_cost_tolerance: DEFAULT_PRIOR_COST_TOLERANCE,
            ground_ankle_height_m: Some(ankle_height_m),
            contact_readings: MillimetreMedian::new(CONTACT_RANGE_M.0, CONTACT_RANGE_M.1),
            cut_height_m: Some(ankle_height_m),
            calibrate_contact: true,
            stature_readings: None,
        }
    }

    /// Whether the subject's stature is read from the frames (default: no; see the module
    /// docs, "The subject's stature"), for a subject whose measurements are not known: each
    /// frame's estimate then gives a reading, [`PoseEstimator::stature_estimate_m`] their
    /// median, and the floor cue cuts at the standing ankle height (the contact's calibration
    /// would read the same relation between the shape's size and the floor twice).
    pub fn with_stature_from_frames(mut self, on: bool) -> Self {
        self.stature_readings =
            on.then(|| MillimetreMedian::new(STATURE_RANGE_M.0, STATURE_RANGE_M.1));
        self.cut_height_m = self.ground_ankle_height_m;
        self.contact_readings.clear();
        self
    }

    /// The subject's stature read from the frames, m: the median of every reading so far (a
    /// stature does not change over a take), to the millimetre, within [`STATURE_RANGE_M`];
    /// `None` before [`STATURE_MIN_READINGS`] frames have been read or when the stature is not
    /// read from the frames.
    pub fn stature_estimate_m(&self) -> Option<Real> {
        let readings = self.stature_readings.as_ref()?;
        if readings.len() < STATURE_MIN_READINGS {
            return None;
        }
        let (lo, hi) = STATURE_RANGE_M;
        readings.median_m().map(|m| m.clamp(lo, hi))
    }

    /// Replaces the subject's body (a stature read from the frames): the floor cue's ankle
    /// height, where it is on, becomes the new body's.
    pub fn set_model(&mut self, model: BodyModel) {
        if self.ground_ankle_height_m.is_some() {
            self.ground_ankle_height_m = Some(model.shape().ankle_height_m());
        }
        self.model = model;
        self.cut_height_m = self.calibrated_cut_height();
    }

    /// Whether the floor cue's contact height is calibrated from the frames (default: yes; see
    /// the module docs, "The height of the contact"). Off, the lower ankle's ray is always cut
    /// at the body's standing ankle height.
    pub fn with_contact_calibration(mut self, on: bool) -> Self {
        self.calibrate_contact = on;
        self.cut_height_m = self.ground_ankle_height_m;
        self.contact_readings.clear();
        self
    }

    /// The height at which the floor cue cuts the lower transferred ankle's viewing ray, m:
    /// the body's standing ankle height until [`CONTACT_MIN_READINGS`] frames have been read,
    /// then (with the calibration on) the median of every frame's contact height so far, kept between the floor and the standing ankle height. `None` when the
    /// floor cue is off.
    pub fn contact_cut_height_m(&self) -> Option<Real> {
        self.cut_height_m
    }

    fn calibrated_cut_height(&self) -> Option<Real> {
        let standing = self.ground_ankle_height_m?;
        Some(
            if self.calibrate_contact && self.stature_readings.is_none() {
                contact_cut_height(&self.contact_readings, standing)
            } else {
                standing
            },
        )
    }

    /// Sets the height of the ankle joint above the floor for the ground-plane scale cue
    /// (default: the body's [`ecpf_core::BodyShape::ankle_height_m`]; `None` turns the cue
    /// off, e.g. for footage where the floor is not at z = 0).
    pub fn with_ground_ankle_height(mut self, height_m: Option<Real>) -> Self {
        self.ground_ankle_height_m = height_m.filter(|h| h.is_finite());
        self.cut_height_m = self.ground_ankle_height_m;
        self.contact_readings.clear();
        self
    }

    /// Sets the cost tolerance of the prior (see [`DEFAULT_PRIOR_COST_TOLERANCE`]).
    pub fn with_prior_cost_tolerance(mut self, tolerance: Real) -> Self {
        self.prior_cost_tolerance = tolerance.max(0.0);
        self
    }

    /// The matcher.
    pub fn matcher(&self) -> &ExemplarMatcher {
        &self.matcher
    }

    /// The shape features of the last frame estimated.
    pub fn last_features(&self) -> &ShapeFeatures {
        &self.frame
    }

    /// Estimates the pose in `gray` seen by `camera`, with the silhouette `mask` if any.
    /// `fallback` supplies what joints cannot tell (twists of straight limbs, the head's
    /// twist): pass the previous estimate. `prior`, when given (the prediction of the pose in
    /// this frame and the direction of travel), picks among matches of nearly equal cost the
    /// one nearest to it, and between each match and its mirror as the module docs say. `None`
    /// when the frame has no usable shape (no edges on the person, no exemplar match, a
    /// degenerate lift).
    pub fn estimate(
        &mut self,
        gray: &GrayImage,
        mask: Option<&GrayImage>,
        camera: &Camera,
        fallback: &BodyState,
        prior: Option<&PosePrior>,
    ) -> Result<Option<PoseEstimate>> {
        // Exemplars are upright: the frame of a rolled camera is matched turned upright (about
        // the silhouette's centre), and the matched joints are turned back. The silhouette is
        // located only for a camera that is not upright at the image's centre (perspective
        // tilts the vertical by a few degrees across an upright camera's image).
        let image_centre = Pt2::new(0.5 * gray.width() as Real, 0.5 * gray.height() as Real);
        let turn = (upright_turn_rad(camera, &image_centre).abs() > 0.5 * ROLL_TOLERANCE_RAD)
            .then(|| {
                let centre = mask
                    .and_then(|m| {
                        foreground_bounds(m.as_raw(), m.width() as usize, m.height() as usize)
                    })
                    .map_or(image_centre, |(x0, y0, x1, y1)| {
                        Pt2::new(0.5 * (x0 + x1) as Real, 0.5 * (y0 + y1) as Real)
                    });
                ImageTurn {
                    centre_px: centre,
                    angle_rad: upright_turn_rad(camera, &centre),
                }
            })
            .filter(|t| t.angle_rad.abs() > ROLL_TOLERANCE_RAD);
        match shape_features_turned_into(
            gray,
            mask,
            turn.as_ref(),
            &self.features,
            &mut self.scratch,
            &mut self.frame,
        ) {
            Ok(()) => {}
            Err(VisionError::Empty { .. }) => return Ok(None),
            Err(e) => return Err(e),
        }
        self.matcher
            .matches_into(&self.frame, &mut self.candidates)?;
        if let Some(back) = turn.map(|t| t.inverse()) {
            for m in &mut self.candidates {
                for p in &mut m.joints_px {
                    *p = back.apply(p);
                }
            }
        }
        let Some(best_cost) = self.candidates.first().map(|m| m.cost) else {
            return Ok(None);
        };
        // Among the matches whose cost is within the tolerance of the best, take the one
        // nearest the prior: silhouettes and edges cannot tell a stride of the left leg from
        // one of the right, nor often front from back, but the last estimate can.
        let tolerance = best_cost * (1.0 + self.prior_cost_tolerance);
        self.lifted.clear();
        let candidates = std::mem::take(&mut self.candidates);
        // With a prior, each match is also read as its mirror image (front for back), and one
        // reading is kept: the one facing the travel, or the one nearer the prior.
        let interpretations: &[bool] = if prior.is_some() {
            &[false, true]
        } else {
            &[false]
        };
        let travel = prior.and_then(|p| p.travel_on_ground);
        // Per kept reading: (distance to the prior, cosine of its facing with the travel).
        let mut scores: Vec<(Real, Real)> = Vec::new();
        for matched in candidates.iter().filter(|m| m.cost <= tolerance) {
            let mut readings: [Option<(Real, Real, PoseEstimate)>; 2] = [None, None];
            for (slot, &mirrored) in readings.iter_mut().zip(interpretations) {
                let Some(estimate) = self.lift(matched, mirrored, camera, fallback) else {
                    continue;
                };
                let distance = match prior {
                    Some(p) => root_aligned_distance(&self.model, &estimate.state, &p.state),
                    None => matched.cost,
                };
                let along = travel.map_or(0.0, |t| {
                    ecpf_core::facing_on_ground(&estimate.state).dot(&t)
                });
                *slot = Some((distance, along, estimate));
            }
            let reading = match readings {
                [Some(a), Some(b)] => {
                    let b_better = if (a.1 - b.1).abs() >= TRAVEL_MARGIN {
                        b.1 > a.1
                    } else {
                        b.0 < a.0
                    };
                    if b_better { b } else { a }
                }
                [Some(r), None] | [None, Some(r)] => r,
                [None, None] => continue,
            };
            scores.push((reading.0, reading.1));
            self.lifted.push(reading.2);
            if prior.is_none() {
                break;
            }
        }
        self.candidates = candidates;
        // A body does not travel backwards: readings facing away from the travel go, unless
        // none faces it.
        if travel.is_some() && scores.iter().any(|s| s.1 >= 0.0) {
            let mut keep = scores.iter().map(|s| s.1 >= 0.0);
            self.lifted.retain(|_| keep.next().unwrap_or(true));
            scores.retain(|s| s.1 >= 0.0);
        }
        let chosen = scores
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.0.total_cmp(&b.1.0))
            .map(|(i, _)| i);
        let chosen = chosen.map(|i| self.lifted[i].clone());
        if let Some(h) = chosen.as_ref().and_then(|e| e.contact_height_m)
            && h.is_finite()
        {
            self.contact_readings.push(h);
            self.cut_height_m = self.calibrated_cut_height();
        }
        if let (Some(readings), Some(h)) = (
            self.stature_readings.as_mut(),
            chosen.as_ref().and_then(|e| e.stature_reading_m),
        ) && h.is_finite()
        {
            readings.push(h);
        }
        Ok(chosen)
    }

    /// The candidates behind the last [`PoseEstimator::estimate`], in increasing order of
    /// matching cost: for every match within the cost tolerance of the best, its reading (as
    /// matched or mirrored) nearer the prior; only the best match without a prior. The
    /// estimate returned is the one nearest the prior; a caller with a better judge of the
    /// frame may pick another (the [`crate::Tracker`] takes the one its image likelihood
    /// prefers).
    pub fn candidates(&self) -> &[PoseEstimate] {
        &self.lifted
    }

    /// Lifts one match, as it is or as its mirror interpretation, to 3D and solves IK.
    fn lift(
        &self,
        matched: &ExemplarMatch,
        mirrored: bool,
        camera: &Camera,
        fallback: &BodyState,
    ) -> Option<PoseEstimate> {
        let exemplar = &self.matcher.set().exemplars()[matched.exemplar];
        let (joints_px, labels) = if mirrored {
            mirror_interpretation(&matched.joints_px, &matched.depth)
        } else {
            (matched.joints_px, matched.depth)
        };
        let uv = joints_px.map(|p| {
            let (x, y) = camera.undistort_pixel(&p);
            Vec2::new(x, y)
        });
        // The exemplar's pose with the subject's proportions, once for its depths and its feet.
        let exemplar_joints = self
            .model
            .forward_kinematics(&exemplar.pose)
            .joints_in_world;
        let into_frame = exemplar_into_frame(exemplar, mirrored, &uv[0], camera);
        let relative =
            into_frame.map(|m| exemplar_relative_depth_m(&exemplar_joints, mirrored, &m, camera));
        // The depth labels of the pose as carried into the frame (the exemplar's own labels,
        // flipped for the mirror, when it cannot be carried).
        let depth = relative
            .map(|r| depth_orders(&r.map(|z| Pt3::new(0.0, 0.0, z))))
            .unwrap_or(labels);
        let k = camera.intrinsics();
        let focal = 0.5 * (k.fx + k.fy);
        // The shape's scale for a subject of the exemplar's body, then of this subject's.
        let s_relative = matched.tps_scale * exemplar.view.px_per_m() / focal;
        let s_shape = s_relative * exemplar.view.stature_m / self.model.shape().stature_m();
        let agrees = |s: Real, tolerance: Real| {
            s.is_finite() && s > 0.0 && (s / s_shape).max(s_shape / s) <= tolerance
        };
        let above = exemplar_ankles_above_lower_m(&exemplar_joints, mirrored);
        let s_ground = self
            .cut_height_m
            .and_then(|h| ground_scale(&joints_px, relative.as_ref()?, above, camera, h));
        let contact_height_m = self
            .cut_height_m
            .filter(|_| s_shape.is_finite() && s_shape > 0.0)
            .and_then(|_| {
                contact_height_for_scale(&joints_px, relative.as_ref()?, above, camera, s_shape)
            });
        // The exemplar's outline runs from its ankles up, a person's from the soles: the
        // stature that outline shows, at the floor's distance, less the feet.
        let stature_reading_m = s_ground
            .map(|s| {
                exemplar.view.stature_m * s_relative / s
                    * (1.0 - ecpf_core::body::ANKLE_HEIGHT_FRACTION)
            })
            .filter(|h| h.is_finite() && *h > 0.0);
        // Taylor's offsets, fused with the exemplar's where foreshortening tells little.
        let prior = relative.as_ref().map(|r| DepthPrior {
            relative_depth_m: r,
            bone_sigma_m: EXEMPLAR_BONE_DEPTH_SIGMA_M,
            joint_sigma: TRANSFER_SIGMA_PX / focal,
        });
        let lift = |scale: ScaleChoice| {
            lift_joints_with_prior(&uv, &depth, self.model.shape(), scale, prior.as_ref())
        };
        let fixed = |s: Real| lift(ScaleChoice::Fixed(s));
        let lifted = if !(s_shape.is_finite() && s_shape > 0.0) {
            lift(ScaleChoice::Perpendicular)
        } else if let Some(s) = s_ground.filter(|&s| agrees(s, GROUND_AGREEMENT)) {
            fixed(s)
        } else {
            match lift(ScaleChoice::Perpendicular) {
                Some(l)
                    if l.scale_source == ecpf_core::lift::ScaleSource::Perpendicular
                        && agrees(l.scale, SCALE_AGREEMENT) =>
                {
                    Some(l)
                }
                _ => fixed(s_shape),
            }
        };
        let lifted = lifted?;
        let world_from_camera = camera.world_from_camera();
        let joints_in_world = lifted.joints_in_camera.map(|p| world_from_camera * p);
        let root = into_frame.map(|m| exemplar_root_in_world(exemplar, mirrored, &m));
        let state =
            self.model
                .inverse_kinematics_with_root(&joints_in_world, root.as_ref(), fallback)?;
        Some(PoseEstimate {
            state,
            joints_in_world,
            scale: lifted.scale,
            matched: matched.clone(),
            mirrored,
            contact_height_m,
            stature_reading_m,
        })
    }
}

/// The exemplar's pelvis orientation carried into the frame by `into_frame`
/// ([`exemplar_into_frame`]), as `world_from_pelvis`; for the mirror interpretation with its
/// sides renamed (`M·R·diag(−1, 1, 1)`, a rotation again).
fn exemplar_root_in_world(
    exemplar: &Exemplar,
    mirrored: bool,
    into_frame: &nalgebra::Matrix3<Real>,
) -> Rot3 {
    let world_from_pelvis = ecpf_core::world_from_pelvis(&exemplar.pose);
    let carried = into_frame * world_from_pelvis.matrix();
    Rot3::from_matrix_unchecked(if mirrored {
        carried * nalgebra::Matrix3::from_diagonal(&Vec3::new(-1.0, 1.0, 1.0))
    } else {
        carried
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::Joint;

    /// A camera 6 m from the origin, 1.9 m up, looking at the pelvis height.
    fn camera() -> Camera {
        let k = ecpf_core::Intrinsics {
            fx: 760.0,
            fy: 760.0,
            cx: 322.0,
            cy: 242.0,
        };
        Camera::look_at(
            "cam",
            644,
            484,
            k,
            Pt3::new(0.5, -6.0, 1.9),
            Pt3::new(0.0, 0.0, 0.9),
        )
        .unwrap()
    }

    /// The ground scale of exact joints: the pelvis somewhere over the floor, the ankles at
    /// the standing height plus `raised_m` (left, right), and the depth offsets and the heights
    /// above the lower ankle that such a pose has.
    fn exact_ground_scale(raised_m: [Real; 2]) -> (Option<Real>, Real) {
        let camera = camera();
        let standing_m = 0.08;
        let mut joints = [Pt3::new(0.3, 0.4, 0.95); JOINT_COUNT];
        joints[Joint::LAnkle.index()] = Pt3::new(0.2, 0.7, standing_m + raised_m[0]);
        joints[Joint::RAnkle.index()] = Pt3::new(0.45, 0.1, standing_m + raised_m[1]);
        let joints_px = joints.map(|j| camera.project(&j).unwrap());
        let in_camera = joints.map(|j| camera.to_camera(&j));
        let relative = in_camera.map(|p| p.z - in_camera[0].z);
        let lower = raised_m[0].min(raised_m[1]);
        let above = raised_m.map(|r| r - lower);
        let scale = ground_scale(&joints_px, &relative, above, &camera, standing_m);
        (scale, 1.0 / in_camera[0].z)
    }

    #[test]
    fn the_contact_height_is_where_the_scale_puts_the_lower_ankle() {
        let camera = camera();
        for (contact_m, raised_m) in [(0.08, [0.0, 0.1]), (0.02, [0.25, 0.0]), (0.0, [0.0, 0.0])] {
            let mut joints = [Pt3::new(0.3, 0.4, 0.95); JOINT_COUNT];
            joints[Joint::LAnkle.index()] = Pt3::new(0.2, 0.7, contact_m + raised_m[0]);
            joints[Joint::RAnkle.index()] = Pt3::new(0.45, 0.1, contact_m + raised_m[1]);
            let joints_px = joints.map(|j| camera.project(&j).unwrap());
            let in_camera = joints.map(|j| camera.to_camera(&j));
            let relative = in_camera.map(|p| p.z - in_camera[0].z);
            let scale = 1.0 / in_camera[0].z;
            let h =
                contact_height_for_scale(&joints_px, &relative, raised_m, &camera, scale).unwrap();
            assert!((h - contact_m).abs() < 1e-9, "{h} m, truth {contact_m} m");
            // A body read 5 % nearer than it is stands on a higher contact.
            let nearer =
                contact_height_for_scale(&joints_px, &relative, raised_m, &camera, scale * 1.05)
                    .unwrap();
            assert!(
                nearer > contact_m + 0.05,
                "{nearer} m against {contact_m} m"
            );
        }
    }

    #[test]
    fn the_cut_height_is_the_readings_median_between_the_floor_and_the_ankle() {
        let standing = 0.06;
        let of = |values: &mut dyn Iterator<Item = Real>| {
            let mut m = MillimetreMedian::new(CONTACT_RANGE_M.0, CONTACT_RANGE_M.1);
            values.for_each(|v| m.push(v));
            m
        };
        let few = of(&mut [0.01; CONTACT_MIN_READINGS - 1].into_iter());
        assert_eq!(contact_cut_height(&few, standing), standing);
        // Flight and noise on a third of the frames do not move the median (to the mm).
        let readings = of(&mut (0..60).map(|i| match i % 3 {
            0 => 0.4,
            1 => 0.0215,
            _ => 0.0305,
        }));
        assert!((contact_cut_height(&readings, standing) - 0.0305).abs() < 1e-9);
        let low = of(&mut (0..30).map(|_| -0.2));
        assert_eq!(contact_cut_height(&low, standing), 0.0);
        let high = of(&mut (0..30).map(|_| 0.3).chain([Real::NAN; 5]));
        assert_eq!(high.len(), 30);
        assert_eq!(contact_cut_height(&high, standing), standing);
    }

    #[test]
    fn the_running_median_counts_every_reading_in_fixed_memory() {
        let mut m = MillimetreMedian::new(0.5, 3.0);
        assert_eq!(m.median_m(), None);
        for v in [1.7123, 1.6002, 9.0, 1.6502, -4.0] {
            m.push(v);
        }
        // 1.6002, 1.6502, 1.7123 and two outside the range, at its ends: the middle is 1.6502.
        assert_eq!(m.len(), 5);
        assert!((m.median_m().unwrap() - 1.6505).abs() < 1e-9);
        for _ in 0..10_000 {
            m.push(1.7002);
        }
        assert!((m.median_m().unwrap() - 1.7005).abs() < 1e-9);
        assert_eq!(m.counts.len(), 2500);
        m.clear();
        assert_eq!((m.len(), m.median_m()), (0, None));
    }

    #[test]
    fn the_floor_gives_the_exact_distance_with_a_foot_raised() {
        for raised_m in [[0.0, 0.0], [0.0, 0.02], [0.12, 0.0], [0.0, 0.3]] {
            let (scale, truth) = exact_ground_scale(raised_m);
            let scale = scale.unwrap();
            assert!(
                (scale / truth - 1.0).abs() < 1e-9,
                "{raised_m:?}: pelvis at {} m, truth {} m",
                1.0 / scale,
                1.0 / truth
            );
        }
    }
}
