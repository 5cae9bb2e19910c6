//! ecpf-vision: the image side of EC-PF.
#![deny(missing_docs)]

mod assignment;
mod background;
mod bytes;
mod edges;
mod error;
mod estimate;
pub mod exemplar;
mod likelihood;
mod points;
mod pose;
mod progress;
mod raster;
mod shape_context;
mod shapeme;
mod simd;
mod tps;
mod tracker;

pub use assignment::*;
pub use background::cleanup::*;
pub use background::model::*;
pub use background::silhouettes::{SilhouetteParams, Silhouettes};
pub use bytes::fnv1a64;
pub use edges::*;
pub use error::{Result, VisionError};
pub use estimate::{
    ExemplarMatch, ExemplarMatcher, FeatureParams, FeatureScratch, ImageTurn, MatchParams,
    ShapeFeatures, shape_features_into, shape_features_turned_into,
};
pub use exemplar::build::{
    BuildReport, Candidate, HeldOutCoverage, JOINT_MARGIN_PX, REFERENCE_STATURE_M, TrainingPose,
    TrainingPoses, VIEW_DESCRIPTOR_LEN, ViewGrid, build_exemplar_set, placed, view_descriptor,
};
pub use exemplar::render::{EXEMPLAR_BACKGROUND, render_exemplar, render_exemplar_with};
pub use exemplar::select::{Selection, SelectionParams, select_views};
pub use exemplar::set::{
    EXEMPLAR_FORMAT_VERSION, EXEMPLAR_MAGIC, Exemplar, ExemplarSet, ExemplarView,
    MAX_EXEMPLAR_POINTS,
};
pub use likelihood::{
    ExtentParams, GroundParams, HeadingParams, ImageLikelihood, JointPriorParams, LikelihoodParams,
    LikelihoodScratch, LikelihoodTerms, PixelExtent, PostureParams, SilhouetteExtent,
    ViewObservation,
};
pub use points::EdgePoint;
pub use pose::{
    CONTACT_MIN_READINGS, DEFAULT_PRIOR_COST_TOLERANCE, EXEMPLAR_BONE_DEPTH_SIGMA_M,
    GROUND_AGREEMENT, PoseEstimate, PoseEstimator, PosePrior, ROLL_TOLERANCE_RAD, SCALE_AGREEMENT,
    STANCE_HEIGHT_M, STATURE_MIN_READINGS, STATURE_RANGE_M, TRANSFER_SIGMA_PX, TRAVEL_MARGIN,
    root_aligned_distance, upright_turn_rad,
};
pub use progress::{Cancel, Progress, Silent, check_cancelled};
pub use raster::{
    ContourLines, Cylinder, DEFAULT_SEGMENT_COLORS, NO_SEGMENT, Rasterizer, RayTable,
    RenderBuffers, body_cylinders, contour_lines,
};
pub use shape_context::*;
pub use shapeme::{
    MAX_TRAINING_DESCRIPTORS, SHAPEME_INDEX_MAGIC, SHAPEME_INDEX_VERSION, ShapemeCodebook,
    ShapemeIndex, chi_squared,
};
pub use tps::ThinPlateSpline;
pub use tracker::{
    FilterKind, FrameResult, ReferenceParts, STATURE_TOLERANCE, StepTimes, Tracker, TrackerConfig,
    TravelConfig, ViewInput,
};
