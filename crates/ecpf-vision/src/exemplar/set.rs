//! Exemplars and their file format: see [`ExemplarSet`].

use ecpf_core::lift::{BONE_COUNT, DepthOrder};
use ecpf_core::{BodyState, JOINT_COUNT, Pt2, Real, STATE_DIM};

use crate::bytes::{Reader, Writer, check_magic};
use crate::error::{Result, VisionError};
use crate::points::EdgePoint;
use crate::shape_context::{
    PackedShapeContexts, ShapeContextParams, ShapeContextScratch, ShapeContexts,
};

/// First bytes of an exemplar file.
pub const EXEMPLAR_MAGIC: &[u8; 8] = b"ECPFEXM\0";

/// Version of the exemplar file format written by this crate (2: each exemplar's view holds
/// the stature of the body it shows).
pub const EXEMPLAR_FORMAT_VERSION: u32 = 2;

/// Largest number of points per exemplar accepted when reading (a hundred times the
/// 100 points exemplars are sampled with). The whole file is bounded too: loading computes
/// shape contexts, whose time grows with the sum over the exemplars of points² and whose
/// memory with the sum of points × bins, so a file asking for more than 2³⁰ point pairs or
/// 2²⁵ histogram values (about 400 MB of descriptors) is refused before anything is computed.
pub const MAX_EXEMPLAR_POINTS: usize = 10_000;

/// Most point pairs (Σ points², the shape-context work) a file may ask for.
const MAX_FILE_POINT_PAIRS: u64 = 1 << 30;

/// Most histogram values (Σ points × bins, the shape-context memory) a file may ask for.
const MAX_FILE_HISTOGRAM_VALUES: u64 = 1 << 25;

/// How an exemplar was seen.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExemplarView {
    /// The subject's heading relative to the camera, rad: `atan2(f_x, f_z)` of the body's
    /// forward axis `f` in camera coordinates, so 0 when the person faces away from the camera
    /// and π/2 when facing the camera's right (+x).
    pub heading_rad: Real,
    /// Elevation of the camera centre above the subject's pelvis, rad: the angle of the
    /// pelvis-to-camera line above the horizontal (positive: the camera looks down).
    pub elevation_rad: Real,
    /// Camera distance from the pelvis, m.
    pub distance_m: Real,
    /// Focal length of the camera it was rendered with, px.
    pub focal_px: Real,
    /// Standing height of the body it shows, m ([`ecpf_core::BodyShape::stature_m`]): a
    /// frame's person of another stature looks larger or smaller by their ratio at the same
    /// distance.
    pub stature_m: Real,
}

impl ExemplarView {
    /// Image scale at the pelvis, px per metre.
    pub fn px_per_m(&self) -> Real {
        self.focal_px / self.distance_m
    }
}

/// One exemplar.
#[derive(Debug, Clone, PartialEq)]
pub struct Exemplar {
    /// Sampled edge points in the exemplar's image, px.
    pub points: Vec<EdgePoint>,
    /// The 15 joints in the exemplar's image, px.
    pub joints_px: [Pt2; JOINT_COUNT],
    /// Relative depth of each bone of [`ecpf_core::lift::BONES`].
    pub depth: [DepthOrder; BONE_COUNT],
    /// The view it was rendered from.
    pub view: ExemplarView,
    /// The 3D pose it shows (in the training take's world frame).
    pub pose: BodyState,
    /// Orientation of the pelvis frame in the exemplar camera's frame (`camera_from_pelvis`),
    /// as a unit quaternion `[w, x, y, z]`.
    pub pelvis_in_camera: [Real; 4],
    /// Unit viewing ray of the exemplar camera through the pelvis, camera frame.
    pub pelvis_ray_in_camera: [Real; 3],
    /// Where it came from, e.g. `walk seed 101 frame 37 heading 45°`.
    pub source: String,
}

impl Exemplar {
    /// [`Exemplar::pelvis_in_camera`] as a rotation (`camera_from_pelvis`); `None` for a
    /// degenerate record.
    pub fn camera_from_pelvis(&self) -> Option<nalgebra::UnitQuaternion<Real>> {
        let [w, x, y, z] = self.pelvis_in_camera;
        nalgebra::UnitQuaternion::try_new(nalgebra::Quaternion::new(w, x, y, z), 1e-9)
    }
}

/// A set of exemplars with their shape contexts, ready for matching.
///
/// Exemplars (§4.2 step 1): 2D views of known 3D poses with the prior knowledge EC-PF transfers
/// to a frame: sampled edge points and their shape contexts, the 2D joints, each bone's
/// relative depth, the view and the 3D pose.
///
/// An [`ExemplarSet`] is saved as one versioned binary file ([`ExemplarSet::to_bytes`],
/// [`ExemplarSet::from_bytes`]): a magic word, the format version, the shape-context settings,
/// then each exemplar's points (with tangents), joints, depth labels, view, pose and source
/// label, and an FNV-1a checksum of everything before it. Shape contexts are recomputed on
/// load (a few ms per hundred exemplars), so the file holds no derived data. Every count is
/// checked against the bytes that remain before anything is allocated, so a corrupted or
/// hostile file is refused with an error, never a panic or a huge allocation.
#[derive(Debug, Clone)]
pub struct ExemplarSet {
    params: ShapeContextParams,
    exemplars: Vec<Exemplar>,
    contexts: Vec<PackedShapeContexts>,
    /// [`ExemplarSet::checksum`], once known (read with the file, or computed on first use).
    checksum: std::sync::OnceLock<u64>,
}

impl ExemplarSet {
    /// A set from exemplars; computes every exemplar's shape contexts with `params`.
    pub fn new(params: ShapeContextParams, exemplars: Vec<Exemplar>) -> Result<Self> {
        params.validate()?;
        if exemplars.iter().any(|e| e.points.is_empty()) {
            return Err(VisionError::Empty {
                what: "exemplar points",
            });
        }
        let one = |(scratch, sc): &mut (ShapeContextScratch, ShapeContexts), e: &Exemplar| {
            ShapeContexts::compute_into(&e.points, &params, scratch, sc)
                .map(|()| PackedShapeContexts::pack(sc))
        };
        let init = || (ShapeContextScratch::default(), ShapeContexts::new());
        // In parallel over exemplars where rayon is on; the first error in the set's order.
        #[cfg(feature = "rayon")]
        let contexts: Vec<Result<PackedShapeContexts>> = {
            use rayon::prelude::*;
            exemplars.par_iter().map_init(init, one).collect()
        };
        #[cfg(not(feature = "rayon"))]
        let contexts: Vec<Result<PackedShapeContexts>> = {
            let mut buffers = init();
            exemplars.iter().map(|e| one(&mut buffers, e)).collect()
        };
        let contexts = contexts.into_iter().collect::<Result<Vec<_>>>()?;
        Ok(Self {
            params,
            exemplars,
            contexts,
            checksum: std::sync::OnceLock::new(),
        })
    }

    /// The shape-context settings all exemplars (and the frames matched to them) use.
    pub fn params(&self) -> &ShapeContextParams {
        &self.params
    }

    /// The exemplars.
    pub fn exemplars(&self) -> &[Exemplar] {
        &self.exemplars
    }

    /// The shape contexts, one per exemplar, in order, packed (a set holds thousands).
    pub fn contexts(&self) -> &[PackedShapeContexts] {
        &self.contexts
    }

    /// Number of exemplars.
    pub fn len(&self) -> usize {
        self.exemplars.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.exemplars.is_empty()
    }

    /// Serialises the set (see [`ExemplarSet`] for the layout).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.bytes(EXEMPLAR_MAGIC);
        w.u32(EXEMPLAR_FORMAT_VERSION);
        w.u32(self.params.radial_bins as u32);
        w.u32(self.params.angular_bins as u32);
        w.f32(self.params.r_inner);
        w.f32(self.params.r_outer);
        w.u64(self.exemplars.len() as u64);
        for e in &self.exemplars {
            w.u32(e.points.len() as u32);
            for p in &e.points {
                w.f32(p.x_px);
                w.f32(p.y_px);
                w.f32(p.tangent_x);
                w.f32(p.tangent_y);
            }
            for j in &e.joints_px {
                w.f64(j.x);
                w.f64(j.y);
            }
            for d in &e.depth {
                w.buf.push(match d {
                    DepthOrder::ChildFarther => 0,
                    DepthOrder::ChildNearer => 1,
                });
            }
            w.f64(e.view.heading_rad);
            w.f64(e.view.elevation_rad);
            w.f64(e.view.distance_m);
            w.f64(e.view.focal_px);
            w.f64(e.view.stature_m);
            for v in e.pose.iter() {
                w.f64(*v);
            }
            for v in e.pelvis_in_camera.iter().chain(&e.pelvis_ray_in_camera) {
                w.f64(*v);
            }
            w.u32(e.source.len() as u32);
            w.bytes(e.source.as_bytes());
        }
        w.finish()
    }

    /// The FNV-1a checksum that the set's file ([`ExemplarSet::to_bytes`]) ends with: the same
    /// for every copy of the set, it ties derived data cached between runs (a
    /// [`crate::ShapemeIndex`]) to the set.
    pub fn checksum(&self) -> u64 {
        *self.checksum.get_or_init(|| {
            let bytes = self.to_bytes();
            let mut tail = [0u8; 8];
            tail.copy_from_slice(&bytes[bytes.len() - 8..]);
            u64::from_le_bytes(tail)
        })
    }

    /// Parses a set written by [`ExemplarSet::to_bytes`]. Errors say what is wrong and at which
    /// byte offset: a wrong magic word, another version, a truncated or corrupted file (bad
    /// checksum), impossible counts, non-finite numbers, and more points than the bounds of
    /// [`MAX_EXEMPLAR_POINTS`] (whose load would take minutes or gigabytes).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let corrupt = |offset: usize, expected: &'static str| VisionError::Corrupt {
            what: "exemplar file",
            offset,
            expected,
        };
        check_magic(
            bytes,
            EXEMPLAR_MAGIC,
            "exemplar file",
            "an ecpf exemplar file (magic ECPFEXM)",
        )?;
        if bytes.len() < EXEMPLAR_MAGIC.len() + 4 + 8 {
            return Err(corrupt(bytes.len(), "a complete header"));
        }
        let mut header = Reader {
            what: "exemplar file",
            bytes,
            pos: EXEMPLAR_MAGIC.len(),
        };
        let version = header.u32()?;
        if version != EXEMPLAR_FORMAT_VERSION {
            return Err(VisionError::InvalidParameter {
                name: "exemplar file version",
                value: version.to_string(),
                expected: "version 2 (rebuild the set with `ecpf exemplars build`)",
            });
        }
        let r = &mut Reader::checked("exemplar file", bytes, header.pos)?;
        let checksum = std::sync::OnceLock::from(u64::from_le_bytes(
            bytes[bytes.len() - 8..]
                .try_into()
                .map_err(|_| corrupt(bytes.len(), "a checksum"))?,
        ));
        let params = ShapeContextParams {
            radial_bins: r.u32()? as usize,
            angular_bins: r.u32()? as usize,
            r_inner: r.f32()?,
            r_outer: r.f32()?,
        };
        params.validate()?;
        let count = r.u64()?;
        // Each exemplar takes at least this many bytes, which bounds the count.
        let min_record = 4 + JOINT_COUNT * 16 + BONE_COUNT + 32 + STATE_DIM * 8 + 56 + 4;
        if count > (r.remaining() / min_record) as u64 {
            return Err(corrupt(r.pos, "an exemplar count that fits the file"));
        }
        let mut exemplars = Vec::with_capacity(count as usize);
        let bins = params.bins() as u64;
        let (mut pairs, mut values) = (0u64, 0u64);
        for _ in 0..count {
            let n = r.u32()? as usize;
            if n > MAX_EXEMPLAR_POINTS || n.saturating_mul(16) > r.remaining() {
                return Err(corrupt(r.pos, "a point count that fits the file"));
            }
            let n64 = n as u64;
            pairs = pairs.saturating_add(n64 * n64);
            values = values.saturating_add(n64.saturating_mul(bins));
            if pairs > MAX_FILE_POINT_PAIRS || values > MAX_FILE_HISTOGRAM_VALUES {
                return Err(VisionError::InvalidParameter {
                    name: "exemplar file size",
                    value: format!(
                        "{} exemplars so far with Σ points² = {pairs} and Σ points × {bins} \
                         bins = {values}",
                        exemplars.len() + 1
                    ),
                    expected: "at most 2^30 point pairs and 2^25 histogram values in the \
                               whole set (the shape contexts computed on load)",
                });
            }
            let mut points = Vec::with_capacity(n);
            for _ in 0..n {
                let p = EdgePoint {
                    x_px: r.f32()?,
                    y_px: r.f32()?,
                    tangent_x: r.f32()?,
                    tangent_y: r.f32()?,
                };
                points.push(p);
            }
            let mut joints_px = [Pt2::origin(); JOINT_COUNT];
            for j in &mut joints_px {
                *j = Pt2::new(r.f64()?, r.f64()?);
            }
            let mut depth = [DepthOrder::ChildFarther; BONE_COUNT];
            for d in &mut depth {
                *d = match r.u8()? {
                    0 => DepthOrder::ChildFarther,
                    1 => DepthOrder::ChildNearer,
                    _ => return Err(corrupt(r.pos - 1, "a depth label 0 or 1")),
                };
            }
            let view = ExemplarView {
                heading_rad: r.f64()?,
                elevation_rad: r.f64()?,
                distance_m: r.f64()?,
                focal_px: r.f64()?,
                stature_m: r.f64()?,
            };
            let mut pose = BodyState::zeros();
            for v in pose.iter_mut() {
                *v = r.f64()?;
            }
            let mut pelvis_in_camera = [0.0; 4];
            for v in &mut pelvis_in_camera {
                *v = r.f64()?;
            }
            let mut pelvis_ray_in_camera = [0.0; 3];
            for v in &mut pelvis_ray_in_camera {
                *v = r.f64()?;
            }
            let len = r.u32()? as usize;
            let text = r.take(len)?;
            let source = String::from_utf8(text.to_vec())
                .map_err(|_| corrupt(r.pos - len, "a UTF-8 source label"))?;
            let finite = points.iter().all(|p| {
                p.x_px.is_finite()
                    && p.y_px.is_finite()
                    && p.tangent_x.is_finite()
                    && p.tangent_y.is_finite()
            }) && joints_px.iter().all(|j| j.x.is_finite() && j.y.is_finite())
                && pose.iter().all(|v| v.is_finite())
                && pelvis_in_camera.iter().all(|v| v.is_finite())
                && pelvis_ray_in_camera.iter().all(|v| v.is_finite())
                && view.heading_rad.is_finite()
                && view.elevation_rad.is_finite()
                && view.distance_m > 0.0
                && view.focal_px > 0.0
                && view.distance_m.is_finite()
                && view.focal_px.is_finite()
                && view.stature_m > 0.0
                && view.stature_m.is_finite();
            if !finite {
                return Err(corrupt(
                    r.pos,
                    "finite numbers and a positive distance, focal length and stature in every exemplar",
                ));
            }
            exemplars.push(Exemplar {
                points,
                joints_px,
                depth,
                view,
                pose,
                pelvis_in_camera,
                pelvis_ray_in_camera,
                source,
            });
        }
        if r.remaining() != 0 {
            return Err(corrupt(r.pos, "no bytes after the last exemplar"));
        }
        let mut set = Self::new(params, exemplars)?;
        set.checksum = checksum;
        Ok(set)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn exemplar(n: usize) -> Exemplar {
        Exemplar {
            points: (0..n)
                .map(|i| EdgePoint {
                    x_px: (i % 97) as f32,
                    y_px: (i / 97) as f32,
                    tangent_x: 1.0,
                    tangent_y: 0.0,
                })
                .collect(),
            joints_px: [Pt2::origin(); JOINT_COUNT],
            depth: [DepthOrder::ChildFarther; BONE_COUNT],
            view: ExemplarView {
                heading_rad: 0.0,
                elevation_rad: 0.1,
                distance_m: 5.0,
                focal_px: 500.0,
                stature_m: 1.7,
            },
            pose: BodyState::zeros(),
            pelvis_in_camera: [1.0, 0.0, 0.0, 0.0],
            pelvis_ray_in_camera: [0.0, 0.0, 1.0],
            source: "test".to_string(),
        }
    }

    /// The bytes of a set without computing its shape contexts (as a hostile file would be).
    fn file(params: ShapeContextParams, exemplars: Vec<Exemplar>) -> Vec<u8> {
        let set = ExemplarSet {
            params,
            exemplars,
            contexts: Vec::new(),
            checksum: std::sync::OnceLock::new(),
        };
        set.to_bytes()
    }

    #[test]
    fn files_whose_shape_contexts_would_take_minutes_or_gigabytes_are_refused() {
        let small = file(ShapeContextParams::default(), vec![exemplar(100)]);
        assert_eq!(ExemplarSet::from_bytes(&small).unwrap().len(), 1);

        let too_many_points = file(
            ShapeContextParams::default(),
            vec![exemplar(MAX_EXEMPLAR_POINTS + 1)],
        );
        assert!(matches!(
            ExemplarSet::from_bytes(&too_many_points),
            Err(VisionError::Corrupt { .. })
        ));

        // 8 200 points × 4 096 bins: 400 MB of descriptors from a 130 kB file.
        let wide = ShapeContextParams {
            radial_bins: 64,
            angular_bins: 64,
            ..ShapeContextParams::default()
        };
        let memory = file(wide, vec![exemplar(8_200)]);
        assert!(matches!(
            ExemplarSet::from_bytes(&memory),
            Err(VisionError::InvalidParameter {
                name: "exemplar file size",
                ..
            })
        ));

        // 11 × 10 000 points: 1.1·10⁹ point pairs from a 1.8 MB file.
        let work = file(
            ShapeContextParams::default(),
            vec![exemplar(MAX_EXEMPLAR_POINTS); 11],
        );
        assert!(matches!(
            ExemplarSet::from_bytes(&work),
            Err(VisionError::InvalidParameter {
                name: "exemplar file size",
                ..
            })
        ));
    }
}
