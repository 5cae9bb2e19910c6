//! [`ReferenceParts`]: the parts of the exemplar estimate `x̂_matched,t` that a diagnosis replaces
//! by a reference state such as the truth's, and the replacement itself (see "Diagnosis" in the
//! tracker module's docs).

use ecpf_core::{BodyState, Pt3, STATE_DIM, dof};

/// Parts of the exemplar estimate `x̂_matched,t` that a diagnosis replaces by a reference
/// state (see the tracker module's docs). Never for results.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReferenceParts {
    /// The pelvis's distance along camera 0's viewing ray through the estimate's pelvis: the
    /// estimate's root moves along that ray to the reference's distance, so its place in
    /// camera 0's image is kept.
    pub depth: bool,
    /// The whole root translation (so also the depth).
    pub position: bool,
    /// The root's yaw, pitch and roll.
    pub orientation: bool,
    /// The joint angles (every value after the root's six).
    pub joints: bool,
    /// Instead of the likelihood's judgement of the estimator's candidates, the candidate
    /// whose state is nearest the reference (mean joint error) is taken; the parts above are
    /// then replaced in it. A frame with a single candidate keeps it.
    pub candidate: bool,
}

impl ReferenceParts {
    /// Every part: the estimate becomes the reference.
    pub const ALL: Self = Self {
        depth: true,
        position: true,
        orientation: true,
        joints: true,
        candidate: false,
    };

    /// `estimate` with the parts taken from `reference`; the depth is measured from
    /// `camera_center_in_world` (camera 0's centre).
    pub fn replace(
        &self,
        estimate: &BodyState,
        reference: &BodyState,
        camera_center_in_world: &Pt3,
    ) -> BodyState {
        let mut out = *estimate;
        let root = |s: &BodyState| Pt3::new(s[dof::ROOT_X], s[dof::ROOT_Y], s[dof::ROOT_Z]);
        if self.position {
            out.fixed_rows_mut::<3>(dof::ROOT_X)
                .copy_from(&reference.fixed_rows::<3>(dof::ROOT_X));
        } else if self.depth
            && let Some(ray) = (root(estimate) - camera_center_in_world).try_normalize(1e-9)
        {
            let shift = ray * (root(reference) - root(estimate)).dot(&ray);
            for (i, v) in shift.iter().enumerate() {
                out[dof::ROOT_X + i] += v;
            }
        }
        if self.orientation {
            out.fixed_rows_mut::<3>(dof::ROOT_YAW)
                .copy_from(&reference.fixed_rows::<3>(dof::ROOT_YAW));
        }
        if self.joints {
            out.rows_mut(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX)
                .copy_from(&reference.rows(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ecpf_core::Real;

    #[test]
    fn a_reference_replaces_only_the_parts_named() {
        let estimate = BodyState::from_fn(|i, _| 0.01 * i as Real + 0.5);
        let reference = BodyState::from_fn(|i, _| -0.02 * i as Real - 0.3);
        let eye = Pt3::new(2.0, -6.0, 1.9);
        let root = |s: &BodyState| Pt3::new(s[0], s[1], s[2]);
        // Everything after the root translation.
        let rest = |s: &BodyState| s.rows(3, STATE_DIM - 3).into_owned();
        let replace = |parts: ReferenceParts| parts.replace(&estimate, &reference, &eye);
        assert_eq!(replace(ReferenceParts::default()), estimate);
        assert_eq!(replace(ReferenceParts::ALL), reference);
        // The choice of candidate is the tracker's, not a part of the state.
        let choice = ReferenceParts {
            candidate: true,
            ..ReferenceParts::default()
        };
        assert_eq!(replace(choice), estimate);

        // Depth: the root slides along the ray from the camera through it, to the reference's
        // distance along that ray; nothing else moves.
        let depth = replace(ReferenceParts {
            depth: true,
            ..ReferenceParts::default()
        });
        let ray = (root(&estimate) - eye).try_normalize(1e-9).unwrap();
        let moved = root(&depth) - eye;
        assert!(moved.cross(&ray).norm() < 1e-12 * moved.norm());
        let along = |p: Pt3| (p - eye).dot(&ray);
        assert!((along(root(&depth)) - along(root(&reference))).abs() < 1e-12);
        assert_ne!(root(&depth), root(&reference));
        assert_eq!(rest(&depth), rest(&estimate));

        let position = replace(ReferenceParts {
            position: true,
            ..ReferenceParts::default()
        });
        assert_eq!(root(&position), root(&reference));
        assert_eq!(rest(&position), rest(&estimate));

        let turned = replace(ReferenceParts {
            orientation: true,
            joints: true,
            ..ReferenceParts::default()
        });
        assert_eq!(root(&turned), root(&estimate));
        assert_eq!(rest(&turned), rest(&reference));
        let orientation = replace(ReferenceParts {
            orientation: true,
            ..ReferenceParts::default()
        });
        assert_eq!(orientation.rows(3, 3), reference.rows(3, 3));
        assert_eq!(
            orientation.rows(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX),
            estimate.rows(dof::NECK_FLEX, STATE_DIM - dof::NECK_FLEX)
        );
    }
}
