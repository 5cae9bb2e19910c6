//! The per-frame exemplar estimate of §4.2: shape features of a frame, pruning against the
//! exemplar shortlist, Kuhn–Munkres matching of the best few, and the transfer of the chosen
//! exemplar's joints to the frame through a regularised thin-plate spline (Mori & Malik 2006).
//!
//! Lifting the transferred joints to 3D and solving IK (the rest of §4.2.2) needs the camera
//! and the body; [`crate::PoseEstimator`] does it.

use std::sync::Arc;

use ecpf_core::lift::{BONE_COUNT, DepthOrder};
use ecpf_core::{JOINT_COUNT, Pt2, Real};
use image::GrayImage;
use imageproc::distance_transform::Norm;

use crate::assignment::{AssignmentSolver, Matching, match_with_outliers};
use crate::background::cleanup::foreground_bounds;
use crate::edges::{
    CannyParams, EdgeScratch, canny_into, edge_points_in_window_into, edge_points_into,
};
use crate::error::{Result, VisionError};
use crate::exemplar::set::ExemplarSet;
use crate::points::EdgePoint;
use crate::shape_context::{
    GroupBounds, PackedShapeContexts, SampleScratch, ShapeContextParams, ShapeContextScratch,
    ShapeContexts, capped_cost_matrix_into, sample_edge_points_with, select_representatives,
    shortlist,
};
use crate::shapeme::{ShapemeIndex, chi_squared};
use crate::tps::ThinPlateSpline;
#[cfg(feature = "rayon")]
use rayon::prelude::*;

/// Settings of the shape features of a frame (and of every exemplar, which must use the same).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureParams {
    /// The edge detector.
    pub canny: CannyParams,
    /// Edges farther than this from the silhouette are clutter and are dropped, px.
    pub roi_dilate_px: u8,
    /// Number of points sampled on the edges.
    pub sample_count: usize,
    /// Keep only edges within `roi_dilate_px` of the silhouette's outline (dropping edges
    /// inside the body: clothing texture and shading, which differ from person to person).
    pub boundary_only: bool,
    /// Shape-context bins.
    pub shape_context: ShapeContextParams,
}

impl Default for FeatureParams {
    fn default() -> Self {
        Self {
            canny: CannyParams {
                low: 30.0,
                high: 90.0,
                ..CannyParams::default()
            },
            roi_dilate_px: 4,
            sample_count: 100,
            boundary_only: false,
            shape_context: ShapeContextParams::default(),
        }
    }
}

/// Reusable buffers of [`shape_features_into`].
#[derive(Debug, Clone, Default)]
pub struct FeatureScratch {
    edges: EdgeScratch,
    /// The part of the frame the edge detector runs on, and its edges.
    window: GrayImage,
    edge_image: GrayImage,
    band: GrayImage,
    pixels: Vec<EdgePoint>,
    sample: SampleScratch,
    contexts: ShapeContextScratch,
}

/// The shape of a frame or exemplar: sampled edge points and their shape contexts.
#[derive(Debug, Clone, Default)]
pub struct ShapeFeatures {
    /// Sampled edge points, px.
    pub points: Vec<EdgePoint>,
    /// Their shape contexts.
    pub contexts: ShapeContexts,
}

/// Extracts the shape of the person in `gray`: Canny edges, kept only within
/// `roi_dilate_px` of the silhouette `mask` when there is one (so background clutter stays
/// out), sampled to `sample_count` points, with their shape contexts. Without a mask every
/// edge is used. Errors when the mask's size differs from the image or no edge is found.
pub fn shape_features_into(
    gray: &GrayImage,
    mask: Option<&GrayImage>,
    params: &FeatureParams,
    scratch: &mut FeatureScratch,
    out: &mut ShapeFeatures,
) -> Result<()> {
    shape_features_turned_into(gray, mask, None, params, scratch, out)
}

/// A turn of the image plane: by `angle_rad` about `centre_px` (+x towards +y, i.e.
/// clockwise on screen, positive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageTurn {
    /// The fixed point, px.
    pub centre_px: Pt2,
    /// The angle, rad.
    pub angle_rad: Real,
}

impl ImageTurn {
    /// `p` turned.
    pub fn apply(&self, p: &Pt2) -> Pt2 {
        let (sin, cos) = self.angle_rad.sin_cos();
        turn_about(p, &self.centre_px, sin, cos)
    }

    /// The opposite turn.
    pub fn inverse(&self) -> Self {
        Self {
            angle_rad: -self.angle_rad,
            ..*self
        }
    }
}

/// [`shape_features_into`] on the image turned by `turn` (the frame of a rolled camera seen
/// upright): the edge pixels and their tangents are turned before they are sampled, in the
/// turned image's row order, so the points are those the turned image itself would give, up
/// to the pixel grid.
pub fn shape_features_turned_into(
    gray: &GrayImage,
    mask: Option<&GrayImage>,
    turn: Option<&ImageTurn>,
    params: &FeatureParams,
    scratch: &mut FeatureScratch,
    out: &mut ShapeFeatures,
) -> Result<()> {
    match mask {
        Some(m) => {
            if m.dimensions() != gray.dimensions() {
                return Err(VisionError::DimensionMismatch {
                    what: "silhouette mask",
                    expected: format!("{}x{} (the image)", gray.width(), gray.height()),
                    got: format!("{}x{}", m.width(), m.height()),
                });
            }
            match silhouette_band_into(
                m,
                params.roi_dilate_px,
                params.boundary_only,
                &mut scratch.band,
            ) {
                Some(origin) => band_edge_points_into(gray, params, origin, scratch)?,
                None => scratch.pixels.clear(),
            }
        }
        None => {
            reshape_gray(&mut scratch.edge_image, gray.width(), gray.height());
            canny_into(
                gray,
                &params.canny,
                &mut scratch.edges,
                &mut scratch.edge_image,
            )?;
            edge_points_into(
                &scratch.edge_image,
                &scratch.edges,
                None,
                &mut scratch.pixels,
            )?
        }
    }
    if scratch.pixels.len() < 3 {
        return Err(VisionError::Empty {
            what: "edges on the person",
        });
    }
    if let Some(turn) = turn {
        let (sin, cos) = turn.angle_rad.sin_cos();
        for p in &mut scratch.pixels {
            let turned = turn_about(
                &Pt2::new(p.x_px.into(), p.y_px.into()),
                &turn.centre_px,
                sin,
                cos,
            );
            let tangent = Pt2::new(p.tangent_x.into(), p.tangent_y.into());
            let tangent = turn_about(&tangent, &Pt2::origin(), sin, cos);
            (p.x_px, p.y_px) = (turned.x as f32, turned.y as f32);
            (p.tangent_x, p.tangent_y) = (tangent.x as f32, tangent.y as f32);
        }
        scratch.pixels.sort_by(|a, b| {
            (a.y_px.round(), a.x_px)
                .partial_cmp(&(b.y_px.round(), b.x_px))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
    }
    sample_edge_points_with(
        &scratch.pixels,
        params.sample_count,
        &mut scratch.sample,
        &mut out.points,
    );
    ShapeContexts::compute_into(
        &out.points,
        &params.shape_context,
        &mut scratch.contexts,
        &mut out.contexts,
    )
}

/// Pixels, beyond the edge detector's reach ([`CannyParams::reach_px`]), by which the window
/// that [`band_edge_points_into`] runs the detector on exceeds the silhouette band: room for
/// hysteresis to follow an edge out of the band and back.
const HYSTERESIS_MARGIN_PX: u32 = 12;

/// The edge pixels of `gray` inside the silhouette band (`scratch.band`, its top-left corner
/// at `(bx, by)` in the image) into `scratch.pixels`, in image coordinates. The edge detector
/// runs only on the band's window grown by its reach and [`HYSTERESIS_MARGIN_PX`] (clipped to
/// the image), not on the whole frame: the pixels are the whole frame's, except where
/// hysteresis would have joined a weak edge to a strong one only along a path leaving that
/// window. (On walk this made the run 1.10–1.18× faster; docs/EXPERIMENTS.md, "Canny on the
/// silhouette's window".)
fn band_edge_points_into(
    gray: &GrayImage,
    params: &FeatureParams,
    (bx, by): (u32, u32),
    scratch: &mut FeatureScratch,
) -> Result<()> {
    let reach = params.canny.reach_px().saturating_add(HYSTERESIS_MARGIN_PX);
    let (w, h) = gray.dimensions();
    let (x0, y0) = (bx.saturating_sub(reach), by.saturating_sub(reach));
    let x1 = bx
        .saturating_add(scratch.band.width())
        .saturating_add(reach)
        .min(w);
    let y1 = by
        .saturating_add(scratch.band.height())
        .saturating_add(reach)
        .min(h);
    let (ww, wh) = (x1 - x0, y1 - y0);
    reshape_gray(&mut scratch.window, ww, wh);
    let (stride, row) = (w as usize, ww as usize);
    for (dst, y) in scratch.window.chunks_exact_mut(row).zip(y0..y1) {
        let start = y as usize * stride + x0 as usize;
        dst.copy_from_slice(&gray.as_raw()[start..start + row]);
    }
    reshape_gray(&mut scratch.edge_image, ww, wh);
    canny_into(
        &scratch.window,
        &params.canny,
        &mut scratch.edges,
        &mut scratch.edge_image,
    )?;
    edge_points_in_window_into(
        &scratch.edge_image,
        &scratch.edges,
        &scratch.band,
        (bx - x0, by - y0),
        &mut scratch.pixels,
    )?;
    let (dx, dy) = (x0 as f32, y0 as f32);
    for p in &mut scratch.pixels {
        p.x_px += dx;
        p.y_px += dy;
    }
    Ok(())
}

/// Makes `image` `w × h`, reusing its buffer (the contents are left to the caller).
fn reshape_gray(image: &mut GrayImage, w: u32, h: u32) {
    if image.dimensions() != (w, h) {
        let mut raw = std::mem::take(image).into_raw();
        raw.resize(w as usize * h as usize, 0);
        *image = GrayImage::from_raw(w, h, raw).unwrap_or_else(|| GrayImage::new(w, h));
    }
}

/// `p` turned about `centre` by the angle whose sine and cosine are given (+x towards +y).
fn turn_about(p: &Pt2, centre: &Pt2, sin: Real, cos: Real) -> Pt2 {
    let d = p - centre;
    Pt2::new(
        centre.x + cos * d.x - sin * d.y,
        centre.y + sin * d.x + cos * d.y,
    )
}

/// The pixels within `radius_px` (L∞) of the silhouette `mask`, less those deeper than
/// `radius_px` inside it when `boundary_only`: into `band` (255 there, 0 elsewhere) over the
/// silhouette's bounding box grown by the radius (clamped to the image), whose origin in the
/// image is returned; `None` for an empty silhouette. Nothing outside that box is within reach
/// of a silhouette pixel, so the band is exactly the whole-image morphology's.
fn silhouette_band_into(
    mask: &GrayImage,
    radius_px: u8,
    boundary_only: bool,
    band: &mut GrayImage,
) -> Option<(u32, u32)> {
    let (w, h) = mask.dimensions();
    let (x0, y0, x1, y1) = foreground_bounds(mask.as_raw(), w as usize, h as usize)?;
    let (x0, y0, x1, y1) = (x0 as u32, y0 as u32, x1 as u32 + 1, y1 as u32 + 1);
    let r = u32::from(radius_px);
    let (x0, y0) = (x0.saturating_sub(r), y0.saturating_sub(r));
    let (x1, y1) = ((x1 + r).min(w), (y1 + r).min(h));
    let crop = image::imageops::crop_imm(mask, x0, y0, x1 - x0, y1 - y0).to_image();
    *band = imageproc::morphology::dilate(&crop, Norm::LInf, radius_px);
    if boundary_only {
        let inner = imageproc::morphology::erode(&crop, Norm::LInf, radius_px);
        for (b, i) in band.iter_mut().zip(inner.iter()) {
            if *i > 0 {
                *b = 0;
            }
        }
    }
    Some((x0, y0))
}

/// Settings of the exemplar matching.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchParams {
    /// Number of exemplars kept by the shapeme ranking for the representative-shape-context
    /// pruning (Mori et al. 2005, §4). 0, or a value at least the set's size, turns the
    /// shapeme stage off, so that every exemplar is ranked exactly. With it on, the pruning's
    /// per-representative normalisation is the mean over the kept exemplars, so its ranking of
    /// them can differ slightly from the exhaustive one restricted to them. On 175 frames of
    /// takes kept apart from the built-in evaluation (walk seeds 2 and 3, jog, turn, stop-go;
    /// the earlier built-in set of 400 exemplars) the best match was the exhaustive one's in
    /// 171 (32 kept; 172 with 64, 164 with 16) and always within 15 % of its cost. The
    /// default, 96, was chosen for the earlier built-in set of 2 400: keeping 32 of them
    /// instead put the nine held-apart takes' summed mean error at 1 102 mm against 1 062 mm
    /// (shortlist 8). The built-in set of 3 600 was measured with 96 too.
    pub prefilter: usize,
    /// Number of shapemes in the codebook learned from the exemplar set.
    pub shapemes: usize,
    /// Number of exemplars kept by the representative-shape-context pruning for full matching;
    /// the matches within the estimator's cost tolerance become the tracker's candidates. The
    /// default, 8, keeps EC-PF near 100 frames/s on two cores. With the earlier built-in 2 400
    /// exemplars, 16 took the nine held-apart takes' summed mean error from 1 071 to 1 031 mm
    /// and walk under the drop from 138 to 130 mm, at about 70 instead of 93 frames/s (frame
    /// decoding excluded): each full match is an eq. (11) cost matrix, a Kuhn–Munkres
    /// assignment and a spline fit.
    pub shortlist: usize,
    /// Number of representative points of the frame used for pruning.
    pub representatives: usize,
    /// Cost of leaving a point unmatched, in units of the normalised eq. (11) distance: a
    /// pair further apart than twice this is left unmatched, so the spline that transfers
    /// the joints fits only the close correspondences. The default, 0.15, was 0.25 until
    /// measured: on walk (particle seeds 0–4) EC-PF's mean error went from 61.4 to 55.3 mm, at
    /// 15 Hz from 76.3 to 58.8 mm, and the nine held-apart takes from 782 to 669 mm (summed,
    /// mean over the same seeds); 0.2 gave walk 58.9 and 0.1 57.1 mm (two seeds of five at
    /// 63–64). The matching cost ([`ExemplarMatch::cost`]) is at most `2 · outlier_cost`, so
    /// the tracker's blend thresholds ([`crate::TrackerConfig::blend`]) scale with it.
    pub outlier_cost: Real,
    /// Regulariser of the thin-plate spline that transfers the joints.
    pub tps_lambda: Real,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            prefilter: 96,
            shapemes: 64,
            shortlist: 8,
            representatives: 16,
            outlier_cost: 0.15,
            tps_lambda: 1.0,
        }
    }
}

impl MatchParams {
    /// Checks the settings: a shortlist, representatives and shapemes of at least 1, a finite
    /// outlier cost > 0 and a finite thin-plate regulariser >= 0.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, value: String, expected: &'static str| {
            Err(VisionError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.shortlist == 0 {
            return bad("shortlist", "0".into(), "at least 1 exemplar");
        }
        if self.representatives == 0 {
            return bad("representatives", "0".into(), "at least 1 point");
        }
        if self.shapemes == 0 {
            return bad("shapemes", "0".into(), "at least 1 shapeme");
        }
        if !(self.outlier_cost.is_finite() && self.outlier_cost > 0.0) {
            return bad(
                "outlier_cost",
                self.outlier_cost.to_string(),
                "a finite cost > 0",
            );
        }
        if !(self.tps_lambda.is_finite() && self.tps_lambda >= 0.0) {
            return bad(
                "tps_lambda",
                self.tps_lambda.to_string(),
                "a finite regulariser >= 0",
            );
        }
        Ok(())
    }
}

/// The best exemplar for a frame and the joints transferred from it.
#[derive(Debug, Clone, PartialEq)]
pub struct ExemplarMatch {
    /// Index of the exemplar in the set.
    pub exemplar: usize,
    /// Matching cost per frame point: eq. (12) with outliers, divided by the number of frame
    /// points; the distances are normalised by the number of points in a histogram, so this
    /// is comparable across frames (0 is a perfect match, `2 · outlier_cost` no match at all).
    pub cost: Real,
    /// The exemplar's joints mapped into the frame, px.
    pub joints_px: [Pt2; JOINT_COUNT],
    /// The exemplar's relative-depth labels.
    pub depth: [DepthOrder; BONE_COUNT],
    /// Number of matched point pairs.
    pub matched: usize,
    /// Magnification of the exemplar-to-frame map (the spline's affine scale).
    pub tps_scale: Real,
}

/// Matches frames against an exemplar set. Keeps its buffers between frames.
#[derive(Debug, Clone)]
pub struct ExemplarMatcher {
    /// Shared, not copied: a set of thousands of exemplars holds over a hundred MB of shape
    /// contexts, and several matchers (one per run of `ecpf compare`) may use one set.
    set: Arc<ExemplarSet>,
    params: MatchParams,
    /// Buffers of the full matches, one per shortlisted exemplar (they run in parallel).
    scratches: Vec<MatchScratch>,
    representatives: Vec<usize>,
    candidates: Vec<(usize, f64)>,
    shapemes: Option<ShapemeIndex>,
    /// The frame's shapeme histogram and its χ² distance to every exemplar.
    histogram: Vec<f32>,
    ranked: Vec<(f32, usize)>,
}

/// Whether a matcher with `params` over `set` ranks by shapemes first: a prefilter that keeps
/// fewer exemplars than the set holds.
fn uses_shapemes(set: &ExemplarSet, params: &MatchParams) -> bool {
    params.prefilter > 0 && params.prefilter < set.len()
}

impl ExemplarMatcher {
    /// A matcher over `set`: an [`ExemplarSet`], or an `Arc` of one to share it between
    /// matchers without copying its shape contexts.
    pub fn new(set: impl Into<Arc<ExemplarSet>>, params: MatchParams) -> Result<Self> {
        Self::with_stage(set.into(), params, |set| {
            ShapemeIndex::build(set, params.shapemes)
        })
    }

    /// [`ExemplarMatcher::new`] with its shapeme stage from `index` (saved by an earlier
    /// matcher over the same set, [`ExemplarMatcher::shapeme_index`]) instead of learned: the
    /// same matcher, without the codebook's k-means and the histograms of every exemplar.
    /// Where `params` use no shapeme stage the index is not needed and is ignored.
    ///
    /// # Errors
    /// As [`ExemplarMatcher::new`], and [`VisionError::InvalidParameter`] when `index` was made
    /// from another set (by [`ExemplarSet::checksum`]) or with another shapeme count.
    pub fn with_shapeme_index(
        set: impl Into<Arc<ExemplarSet>>,
        params: MatchParams,
        index: ShapemeIndex,
    ) -> Result<Self> {
        Self::with_stage(set.into(), params, |set| {
            index.check_belongs(set, params.shapemes).map(|()| index)
        })
    }

    /// The matcher over `set`, with the shapeme stage from `stage` where `params` use one.
    fn with_stage(
        set: Arc<ExemplarSet>,
        params: MatchParams,
        stage: impl FnOnce(&ExemplarSet) -> Result<ShapemeIndex>,
    ) -> Result<Self> {
        if set.is_empty() {
            return Err(VisionError::Empty {
                what: "exemplar set",
            });
        }
        params.validate()?;
        let shapemes = if uses_shapemes(&set, &params) {
            Some(stage(&set)?)
        } else {
            None
        };
        Ok(Self {
            set,
            params,
            scratches: Vec::new(),
            representatives: Vec::new(),
            candidates: Vec::new(),
            shapemes,
            histogram: Vec::new(),
            ranked: Vec::new(),
        })
    }

    /// The shapeme stage's codebook and histograms, to save for
    /// [`ExemplarMatcher::with_shapeme_index`]; `None` when the settings use no shapeme stage.
    pub fn shapeme_index(&self) -> Option<&ShapemeIndex> {
        self.shapemes.as_ref()
    }

    /// Indices of the exemplars the representative-shape-context pruning looks at, in
    /// increasing order: the `prefilter` nearest to `frame` by the χ² distance of shapeme
    /// histograms (ties to the lower index), or every exemplar without a shapeme stage.
    fn prefiltered(&mut self, frame: &ShapeFeatures) -> Result<Option<Vec<usize>>> {
        let Some(index) = &self.shapemes else {
            return Ok(None);
        };
        index
            .codebook()
            .histogram_into(&frame.contexts, &mut self.histogram)?;
        let k = index.codebook().len().max(1);
        self.ranked.clear();
        self.ranked.extend(
            index
                .histograms()
                .chunks_exact(k)
                .enumerate()
                .map(|(e, h)| (chi_squared(&self.histogram, h), e)),
        );
        let keep = self.params.prefilter.min(self.ranked.len());
        let by_distance =
            |a: &(f32, usize), b: &(f32, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        if keep < self.ranked.len() {
            self.ranked.select_nth_unstable_by(keep, by_distance);
        }
        let mut kept: Vec<usize> = self.ranked[..keep].iter().map(|&(_, e)| e).collect();
        kept.sort_unstable();
        Ok(Some(kept))
    }

    /// The exemplar set.
    pub fn set(&self) -> &ExemplarSet {
        &self.set
    }

    /// The settings.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// The best exemplar for `frame` (from [`shape_features_into`] with the set's
    /// shape-context settings), or `None` when no exemplar matches enough points to transfer
    /// the joints.
    pub fn best_match(&mut self, frame: &ShapeFeatures) -> Result<Option<ExemplarMatch>> {
        let mut all = Vec::new();
        self.matches_into(frame, &mut all)?;
        Ok(all.into_iter().next())
    }

    /// Every shortlisted exemplar fully matched to `frame`, best (lowest cost) first, with its
    /// joints transferred. Candidates with fewer than three matched points are left out.
    pub fn matches_into(
        &mut self,
        frame: &ShapeFeatures,
        out: &mut Vec<ExemplarMatch>,
    ) -> Result<()> {
        out.clear();
        let n = frame.points.len();
        if n < 3 {
            return Ok(());
        }
        select_representatives(
            &frame.points,
            self.params.representatives.min(n),
            &mut self.representatives,
        );
        match self.prefiltered(frame)? {
            Some(kept) => {
                let subset: Vec<&PackedShapeContexts> =
                    kept.iter().map(|&e| &self.set.contexts()[e]).collect();
                shortlist(
                    &frame.contexts,
                    &self.representatives,
                    &subset,
                    self.params.shortlist,
                    &mut self.candidates,
                )?;
                for c in &mut self.candidates {
                    c.0 = kept[c.0];
                }
            }
            None => shortlist(
                &frame.contexts,
                &self.representatives,
                self.set.contexts(),
                self.params.shortlist,
                &mut self.candidates,
            )?,
        }
        let (set, params) = (&self.set, &self.params);
        let count = self.candidates.len();
        self.scratches
            .resize_with(count.max(self.scratches.len()), MatchScratch::default);
        let one = |(&(index, _), scratch): (&(usize, f64), &mut MatchScratch)| {
            match_exemplar(set, params, frame, index, scratch)
        };
        #[cfg(feature = "rayon")]
        let results: Vec<Result<Option<ExemplarMatch>>> = self
            .candidates
            .par_iter()
            .zip(self.scratches[..count].par_iter_mut())
            .map(one)
            .collect();
        #[cfg(not(feature = "rayon"))]
        let results: Vec<Result<Option<ExemplarMatch>>> = self
            .candidates
            .iter()
            .zip(&mut self.scratches[..count])
            .map(one)
            .collect();
        for r in results {
            if let Some(m) = r? {
                out.push(m);
            }
        }
        out.sort_by(|a, b| a.cost.total_cmp(&b.cost).then(a.exemplar.cmp(&b.exemplar)));
        Ok(())
    }
}

/// Buffers of one full match.
#[derive(Debug, Clone, Default)]
struct MatchScratch {
    /// The exemplar's shape contexts, unpacked.
    exemplar: ShapeContexts,
    /// Their group sums, for the bounds that spare eq. (11) where a cost reaches the cap.
    exemplar_groups: GroupBounds,
    solver: AssignmentSolver,
    cost: Vec<f64>,
    matching: Matching,
}

/// Matches `frame` to exemplar `index` with Kuhn–Munkres (outliers allowed) and transfers its
/// joints through a thin-plate spline; `None` when fewer than three points match or the spline
/// is degenerate.
fn match_exemplar(
    set: &ExemplarSet,
    params: &MatchParams,
    frame: &ShapeFeatures,
    index: usize,
    scratch: &mut MatchScratch,
) -> Result<Option<ExemplarMatch>> {
    let n = frame.points.len();
    set.contexts()[index].unpack_into(&mut scratch.exemplar);
    let m = scratch.exemplar.len();
    // Normalise eq. (11) by the number of other points in a histogram, so costs do not grow
    // with the sample count. Costs at or above twice the outlier cost all mean "both
    // unmatched" to the assignment, so they are capped there, which spares most of eq. (11).
    let scale = 1.0 / (n.max(m).saturating_sub(1).max(1)) as f64;
    capped_cost_matrix_into(
        &frame.contexts,
        &scratch.exemplar,
        scale,
        2.0 * params.outlier_cost,
        &mut scratch.exemplar_groups,
        &mut scratch.cost,
    )?;
    match_with_outliers(
        &mut scratch.solver,
        &scratch.cost,
        n,
        m,
        params.outlier_cost,
        &mut scratch.matching,
    )?;
    let pairs = &scratch.matching.pairs;
    if pairs.len() < 3 {
        return Ok(None);
    }
    let exemplar = &set.exemplars()[index];
    let source: Vec<Pt2> = pairs
        .iter()
        .map(|&(_, j)| {
            let p = exemplar.points[j];
            Pt2::new(p.x_px as Real, p.y_px as Real)
        })
        .collect();
    let target: Vec<Pt2> = pairs
        .iter()
        .map(|&(i, _)| {
            let p = frame.points[i];
            Pt2::new(p.x_px as Real, p.y_px as Real)
        })
        .collect();
    let Ok(tps) = ThinPlateSpline::fit(&source, &target, params.tps_lambda) else {
        return Ok(None);
    };
    Ok(Some(ExemplarMatch {
        exemplar: index,
        cost: scratch.matching.total_cost / n as Real,
        joints_px: exemplar.joints_px.map(|j| tps.apply(&j)),
        depth: exemplar.depth,
        matched: pairs.len(),
        tps_scale: tps.affine_scale(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A mask of a few rectangles, some touching the image border.
    fn mask(w: u32, h: u32, boxes: &[(u32, u32, u32, u32)]) -> GrayImage {
        let mut m = GrayImage::new(w, h);
        for &(x0, y0, x1, y1) in boxes {
            for y in y0..y1.min(h) {
                for x in x0..x1.min(w) {
                    m.put_pixel(x, y, image::Luma([255]));
                }
            }
        }
        m
    }

    /// A striped figure in a box, a cluttered patch far from it, and a box touching the
    /// image's border (where the window is clipped).
    fn cluttered_frame(w: u32, h: u32) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            let v = if (60..100).contains(&x) && (30..95).contains(&y) {
                if (x / 3 + y / 7) % 2 == 0 { 200 } else { 150 }
            } else if x < 25 && y < 25 {
                ((x * 37 + y * 91) % 251) as u8
            } else if x >= 140 && y >= 80 {
                220
            } else {
                60
            };
            image::Luma([v])
        })
    }

    #[test]
    fn the_band_window_finds_the_whole_frames_edges() {
        let (w, h) = (160, 120);
        let gray = cluttered_frame(w, h);
        let params = FeatureParams::default();
        for boxes in [vec![(60, 30, 100, 95)], vec![(140, 80, 160, 120)]] {
            let m = mask(w, h, &boxes);
            let mut scratch = FeatureScratch::default();
            let origin =
                silhouette_band_into(&m, params.roi_dilate_px, false, &mut scratch.band).unwrap();
            band_edge_points_into(&gray, &params, origin, &mut scratch).unwrap();
            let mut edges = EdgeScratch::default();
            let mut edge_image = GrayImage::new(w, h);
            canny_into(&gray, &params.canny, &mut edges, &mut edge_image).unwrap();
            let mut whole = Vec::new();
            edge_points_in_window_into(&edge_image, &edges, &scratch.band, origin, &mut whole)
                .unwrap();
            assert!(whole.len() > 20, "{boxes:?}: {} edge pixels", whole.len());
            assert_eq!(scratch.pixels, whole, "{boxes:?}");
        }
    }

    #[test]
    fn the_bounding_box_band_equals_the_whole_image_morphology() {
        let cases = [
            vec![(20, 15, 30, 40)],
            vec![(0, 0, 5, 5), (50, 30, 64, 48)],
            vec![(10, 0, 12, 48)],
            vec![],
        ];
        for boxes in &cases {
            let m = mask(64, 48, boxes);
            for (radius, boundary_only) in [(0, false), (3, false), (4, true), (9, true)] {
                let mut expected = imageproc::morphology::dilate(&m, Norm::LInf, radius);
                if boundary_only {
                    let inner = imageproc::morphology::erode(&m, Norm::LInf, radius);
                    for (b, i) in expected.iter_mut().zip(inner.iter()) {
                        if *i > 0 {
                            *b = 0;
                        }
                    }
                }
                let mut band = GrayImage::new(3, 3);
                let whole = |band: &GrayImage, origin: Option<(u32, u32)>| {
                    let mut out = GrayImage::new(m.width(), m.height());
                    if let Some((x, y)) = origin {
                        image::imageops::replace(&mut out, band, i64::from(x), i64::from(y));
                    }
                    out
                };
                let origin = silhouette_band_into(&m, radius, boundary_only, &mut band);
                assert_eq!(origin.is_none(), boxes.is_empty());
                assert_eq!(
                    whole(&band, origin),
                    expected,
                    "{boxes:?} r {radius} boundary {boundary_only}"
                );
                // Reusing the buffer gives the same.
                let origin = silhouette_band_into(&m, radius, boundary_only, &mut band);
                assert_eq!(whole(&band, origin), expected);
            }
        }
    }

    #[test]
    fn a_mask_with_an_oversized_buffer_reads_only_its_pixels() {
        let m = mask(16, 8, &[(4, 2, 6, 5)]);
        let mut raw = m.as_raw().clone();
        raw.extend(std::iter::repeat_n(255, 16 * 4));
        let Some(oversized) = GrayImage::from_raw(16, 8, raw) else {
            return; // this version of `image` refuses oversized buffers: nothing to check
        };
        let (mut a, mut b) = (GrayImage::new(1, 1), GrayImage::new(1, 1));
        let oa = silhouette_band_into(&m, 2, true, &mut a);
        let ob = silhouette_band_into(&oversized, 2, true, &mut b);
        assert_eq!((oa, a), (ob, b));
    }
}
