//! ecpf-vision: the image side of EC-PF.
#![deny(missing_docs)]

mod assignment;
mod background;
mod edges;
mod error;
mod estimate;
mod exemplar;
mod likelihood;
mod points;
mod pose;
mod raster;
mod shape_context;
mod shapeme;
mod tps;
mod tracker;

pub use assignment::*;
pub use background::*;
pub use edges::*;
pub use error::{Result, VisionError};
pub use estimate::{
    ExemplarMatch, ExemplarMatcher, FeatureParams, FeatureScratch, ImageTurn, MatchParams,
    ShapeFeatures, shape_features_into, shape_features_turned_into,
};
pub use exemplar::{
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
    DEFAULT_PRIOR_COST_TOLERANCE, EXEMPLAR_BONE_DEPTH_SIGMA_M, GROUND_AGREEMENT, PoseEstimate,
    PoseEstimator, PosePrior, ROLL_TOLERANCE_RAD, SCALE_AGREEMENT, STANCE_HEIGHT_M,
    TRANSFER_SIGMA_PX, TRAVEL_MARGIN, render_exemplar, root_aligned_distance, upright_turn_rad,
};
pub use raster::{
    ContourLines, Cylinder, DEFAULT_SEGMENT_COLORS, NO_SEGMENT, Rasterizer, RayTable,
    RenderBuffers, body_cylinders, contour_lines,
};
pub use shape_context::*;
pub use shapeme::{MAX_TRAINING_DESCRIPTORS, ShapemeCodebook, chi_squared};
pub use tps::ThinPlateSpline;
pub use tracker::{
    FilterKind, FrameResult, ReferenceParts, StepTimes, Tracker, TrackerConfig, TravelConfig,
    ViewInput,
};
