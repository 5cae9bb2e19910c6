//! The per-frame exemplar estimate of §4.2: shape features of a frame, pruning against the
//! exemplar shortlist, Kuhn–Munkres matching of the best few, and the transfer of the chosen
//! exemplar's joints to the frame through a regularised thin-plate spline (Mori & Malik 2006).
//!
//! Lifting the transferred joints to 3D and solving IK (the rest of §4.2.2) needs the camera
//! and the body; [`crate::PoseEstimator`] does it.

use ecpf_core::lift::{BONE_COUNT, DepthOrder};
use ecpf_core::{JOINT_COUNT, Pt2, Real};
use image::GrayImage;
use imageproc::distance_transform::Norm;

use crate::assignment::{AssignmentSolver, Matching, match_with_outliers};
use crate::edges::{CannyParams, EdgeScratch, canny_into, edge_points_into};
use crate::error::{Result, VisionError};
use crate::exemplar::ExemplarSet;
use crate::points::EdgePoint;
use crate::shape_context::{
    SampleScratch, ShapeContextParams, ShapeContextScratch, ShapeContexts, cost_matrix_into,
    sample_edge_points_with, select_representatives, shortlist,
};
use crate::tps::ThinPlateSpline;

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
    edge_image: GrayImage,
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
    if scratch.edge_image.dimensions() != gray.dimensions() {
        scratch.edge_image = GrayImage::new(gray.width(), gray.height());
    }
    canny_into(
        gray,
        &params.canny,
        &mut scratch.edges,
        &mut scratch.edge_image,
    )?;
    let roi = match mask {
        Some(m) => {
            if m.dimensions() != gray.dimensions() {
                return Err(VisionError::DimensionMismatch {
                    what: "silhouette mask",
                    expected: format!("{}x{} (the image)", gray.width(), gray.height()),
                    got: format!("{}x{}", m.width(), m.height()),
                });
            }
            let mut band = imageproc::morphology::dilate(m, Norm::LInf, params.roi_dilate_px);
            if params.boundary_only {
                let inner = imageproc::morphology::erode(m, Norm::LInf, params.roi_dilate_px);
                for (b, i) in band.iter_mut().zip(inner.iter()) {
                    if *i > 0 {
                        *b = 0;
                    }
                }
            }
            Some(band)
        }
        None => None,
    };
    edge_points_into(
        &scratch.edge_image,
        &scratch.edges,
        roi.as_ref(),
        &mut scratch.pixels,
    )?;
    if scratch.pixels.len() < 3 {
        return Err(VisionError::Empty {
            what: "edges on the person",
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

/// Settings of the exemplar matching.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchParams {
    /// Number of exemplars kept by the representative-shape-context pruning for full matching.
    pub shortlist: usize,
    /// Number of representative points of the frame used for pruning.
    pub representatives: usize,
    /// Cost of leaving a point unmatched, in units of the normalised eq. (11) distance.
    pub outlier_cost: Real,
    /// Regulariser of the thin-plate spline that transfers the joints.
    pub tps_lambda: Real,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            shortlist: 8,
            representatives: 16,
            outlier_cost: 0.25,
            tps_lambda: 1.0,
        }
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
    set: ExemplarSet,
    params: MatchParams,
    solver: AssignmentSolver,
    cost: Vec<f64>,
    matching: Matching,
    representatives: Vec<usize>,
    candidates: Vec<(usize, f64)>,
}

impl ExemplarMatcher {
    /// A matcher over `set`.
    pub fn new(set: ExemplarSet, params: MatchParams) -> Result<Self> {
        if set.is_empty() {
            return Err(VisionError::Empty {
                what: "exemplar set",
            });
        }
        if params.shortlist == 0 || params.representatives == 0 {
            return Err(VisionError::InvalidParameter {
                name: "shortlist",
                value: format!("{} / {}", params.shortlist, params.representatives),
                expected: "a shortlist and a representative count of at least 1",
            });
        }
        let valid = params.outlier_cost.is_finite()
            && params.outlier_cost > 0.0
            && params.tps_lambda.is_finite()
            && params.tps_lambda >= 0.0;
        if !valid {
            return Err(VisionError::InvalidParameter {
                name: "outlier_cost",
                value: format!("{} (tps_lambda {})", params.outlier_cost, params.tps_lambda),
                expected: "outlier_cost > 0 and tps_lambda >= 0, finite",
            });
        }
        Ok(Self {
            set,
            params,
            solver: AssignmentSolver::new(),
            cost: Vec::new(),
            matching: Matching::new(),
            representatives: Vec::new(),
            candidates: Vec::new(),
        })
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
        shortlist(
            &frame.contexts,
            &self.representatives,
            self.set.contexts(),
            self.params.shortlist,
            &mut self.candidates,
        )?;
        for &(index, _) in &self.candidates {
            let exemplar_sc = &self.set.contexts()[index];
            let m = exemplar_sc.len();
            cost_matrix_into(&frame.contexts, exemplar_sc, &mut self.cost)?;
            // Normalise eq. (11) by the number of other points in a histogram, so costs do not
            // grow with the sample count.
            let scale = 1.0 / (n.max(m).saturating_sub(1).max(1)) as f64;
            for c in &mut self.cost {
                *c *= scale;
            }
            match_with_outliers(
                &mut self.solver,
                &self.cost,
                n,
                m,
                self.params.outlier_cost,
                &mut self.matching,
            )?;
            let pairs = &self.matching.pairs;
            if pairs.len() < 3 {
                continue;
            }
            let exemplar = &self.set.exemplars()[index];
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
            let Ok(tps) = ThinPlateSpline::fit(&source, &target, self.params.tps_lambda) else {
                continue;
            };
            out.push(ExemplarMatch {
                exemplar: index,
                cost: self.matching.total_cost / n as Real,
                joints_px: exemplar.joints_px.map(|j| tps.apply(&j)),
                depth: exemplar.depth,
                matched: pairs.len(),
                tps_scale: tps.affine_scale(),
            });
        }
        out.sort_by(|a, b| a.cost.total_cmp(&b.cost).then(a.exemplar.cmp(&b.exemplar)));
        Ok(())
    }
}
