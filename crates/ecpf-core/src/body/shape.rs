//! The subject's measurements ([`BodyShape`]): segment lengths and cylinder radii, the shoulder
//! and hip widths, the standing ankle height, and their checks.

use serde::{Deserialize, Serialize};

use super::Segment;
use crate::error::{CoreError, Result};
use crate::math::Real;

/// Segment lengths in metres (Table 2). Left and right share one length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentLengths {
    /// Pelvis to thorax.
    pub torso: Real,
    /// Thorax to the top of the head (neck included).
    pub head: Real,
    /// Shoulder to elbow.
    pub upper_arm: Real,
    /// Elbow to wrist.
    pub lower_arm: Real,
    /// Hip to knee.
    pub thigh: Real,
    /// Knee to ankle.
    pub calf: Real,
}

impl Default for SegmentLengths {
    /// Table 2 of the paper.
    fn default() -> Self {
        Self {
            torso: 0.46,
            head: 0.30,
            upper_arm: 0.25,
            lower_arm: 0.25,
            thigh: 0.43,
            calf: 0.40,
        }
    }
}

/// Cylinder radii in metres. The defaults are average adult values (half the mid-segment
/// breadth of ANSUR-style anthropometry, rounded); the torso cylinder stands for the trunk's
/// half width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentRadii {
    /// Torso radius.
    pub torso: Real,
    /// Head (and neck) radius.
    pub head: Real,
    /// Upper-arm radius.
    pub upper_arm: Real,
    /// Lower-arm radius.
    pub lower_arm: Real,
    /// Thigh radius.
    pub thigh: Real,
    /// Calf radius.
    pub calf: Real,
}

impl Default for SegmentRadii {
    fn default() -> Self {
        Self {
            torso: 0.14,
            head: 0.09,
            upper_arm: 0.045,
            lower_arm: 0.035,
            thigh: 0.075,
            calf: 0.055,
        }
    }
}

/// The subject's measurements: the `body` object of the sequence format. Every field is
/// optional there; missing ones take the defaults (Table 2 and average widths).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BodyShape {
    /// Segment lengths, m.
    pub lengths_m: SegmentLengths,
    /// Cylinder radii, m (an ecpf extension of the format's `body` object).
    pub radii_m: SegmentRadii,
    /// Distance between the two shoulder joints, m.
    pub shoulder_width_m: Real,
    /// Distance between the two hip joints, m.
    pub hip_width_m: Real,
}

impl Default for BodyShape {
    fn default() -> Self {
        Self {
            lengths_m: SegmentLengths::default(),
            radii_m: SegmentRadii::default(),
            shoulder_width_m: 0.36,
            hip_width_m: 0.18,
        }
    }
}

/// Height of the ankle joint above the floor as a fraction of stature (Winter, *Biomechanics
/// and Motor Control of Human Movement*, Wiley, 2009, Fig. 4.1: the lateral malleolus at
/// 0.039 × stature).
pub const ANKLE_HEIGHT_FRACTION: Real = 0.039;

impl BodyShape {
    /// Height of the ankle joint above the floor when standing, m: [`ANKLE_HEIGHT_FRACTION`]
    /// of the stature, which is the calf, thigh, torso and head lengths plus the ankle height.
    pub fn ankle_height_m(&self) -> Real {
        ANKLE_HEIGHT_FRACTION / (1.0 - ANKLE_HEIGHT_FRACTION) * self.chain_m()
    }

    /// Standing height, m: the calf, thigh, torso and head lengths plus the ankle height.
    pub fn stature_m(&self) -> Real {
        self.chain_m() / (1.0 - ANKLE_HEIGHT_FRACTION)
    }

    /// The calf, thigh, torso and head lengths, m.
    fn chain_m(&self) -> Real {
        let l = &self.lengths_m;
        l.calf + l.thigh + l.torso + l.head
    }

    /// The same body `factor` times as large: every length, radius and width scaled alike.
    pub fn scaled(&self, factor: Real) -> Self {
        let (l, r) = (&self.lengths_m, &self.radii_m);
        Self {
            lengths_m: SegmentLengths {
                torso: l.torso * factor,
                head: l.head * factor,
                upper_arm: l.upper_arm * factor,
                lower_arm: l.lower_arm * factor,
                thigh: l.thigh * factor,
                calf: l.calf * factor,
            },
            radii_m: SegmentRadii {
                torso: r.torso * factor,
                head: r.head * factor,
                upper_arm: r.upper_arm * factor,
                lower_arm: r.lower_arm * factor,
                thigh: r.thigh * factor,
                calf: r.calf * factor,
            },
            shoulder_width_m: self.shoulder_width_m * factor,
            hip_width_m: self.hip_width_m * factor,
        }
    }

    /// Checks that every measurement is finite and in a human range (lengths 0.01–2 m,
    /// radii 0.001–1 m). The error names the field, e.g. `body.lengths_m.thigh`.
    pub fn validate(&self) -> Result<()> {
        let l = &self.lengths_m;
        let r = &self.radii_m;
        let fields = [
            ("body.lengths_m.torso", l.torso, 0.01, 2.0),
            ("body.lengths_m.head", l.head, 0.01, 2.0),
            ("body.lengths_m.upper_arm", l.upper_arm, 0.01, 2.0),
            ("body.lengths_m.lower_arm", l.lower_arm, 0.01, 2.0),
            ("body.lengths_m.thigh", l.thigh, 0.01, 2.0),
            ("body.lengths_m.calf", l.calf, 0.01, 2.0),
            ("body.radii_m.torso", r.torso, 0.001, 1.0),
            ("body.radii_m.head", r.head, 0.001, 1.0),
            ("body.radii_m.upper_arm", r.upper_arm, 0.001, 1.0),
            ("body.radii_m.lower_arm", r.lower_arm, 0.001, 1.0),
            ("body.radii_m.thigh", r.thigh, 0.001, 1.0),
            ("body.radii_m.calf", r.calf, 0.001, 1.0),
            ("body.shoulder_width_m", self.shoulder_width_m, 0.01, 2.0),
            ("body.hip_width_m", self.hip_width_m, 0.01, 2.0),
        ];
        for (field, value, lo, hi) in fields {
            if !value.is_finite() {
                return Err(CoreError::NonFinite {
                    field: field.to_string(),
                    value,
                });
            }
            if !(lo..=hi).contains(&value) {
                return Err(CoreError::OutOfRange {
                    field: field.to_string(),
                    value,
                    expected: format!("{lo} m to {hi} m"),
                });
            }
        }
        Ok(())
    }

    /// Length of a segment, m.
    pub fn length_m(&self, segment: Segment) -> Real {
        let l = &self.lengths_m;
        match segment {
            Segment::Torso => l.torso,
            Segment::Head => l.head,
            Segment::LUpperArm | Segment::RUpperArm => l.upper_arm,
            Segment::LLowerArm | Segment::RLowerArm => l.lower_arm,
            Segment::LThigh | Segment::RThigh => l.thigh,
            Segment::LCalf | Segment::RCalf => l.calf,
        }
    }

    /// Cylinder radius of a segment, m.
    pub fn radius_m(&self, segment: Segment) -> Real {
        let r = &self.radii_m;
        match segment {
            Segment::Torso => r.torso,
            Segment::Head => r.head,
            Segment::LUpperArm | Segment::RUpperArm => r.upper_arm,
            Segment::LLowerArm | Segment::RLowerArm => r.lower_arm,
            Segment::LThigh | Segment::RThigh => r.thigh,
            Segment::LCalf | Segment::RCalf => r.calf,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::body::BodyModel;
    #[test]
    fn invalid_shape_names_the_field() {
        let mut shape = BodyShape::default();
        shape.lengths_m.thigh = -0.4;
        let err = BodyModel::new(shape).unwrap_err();
        assert!(err.to_string().contains("body.lengths_m.thigh"), "{err}");
    }

    #[test]
    fn a_scaled_body_has_the_scaled_stature_and_ankle_height() {
        let shape = BodyShape::default();
        let half = shape.scaled(0.5);
        assert!((half.stature_m() - 0.5 * shape.stature_m()).abs() < 1e-12);
        assert!((half.ankle_height_m() - 0.5 * shape.ankle_height_m()).abs() < 1e-12);
        assert!((half.radii_m.thigh - 0.5 * shape.radii_m.thigh).abs() < 1e-12);
        assert!((half.hip_width_m - 0.5 * shape.hip_width_m).abs() < 1e-12);
        // Table 2: 0.40 + 0.43 + 0.46 + 0.30 m of chain over 0.961 of the stature.
        assert!((shape.stature_m() - 1.59 / 0.961).abs() < 1e-9);
        assert!(
            (shape.stature_m() - shape.ankle_height_m() - 1.59).abs() < 1e-9,
            "the stature is the chain plus the ankle height"
        );
    }
}
