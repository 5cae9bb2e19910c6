//! The parsed file ([`Bvh`]): the hierarchy, every frame's channel values, and the skeleton's
//! forward kinematics in the file's own units and axes.

use std::path::{Path, PathBuf};

use ecpf_core::{Pt3, Rot3, Vec3};

use crate::error::{Error, Result};

/// One channel of a BVH joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Translation along x, file units.
    Xposition,
    /// Translation along y, file units.
    Yposition,
    /// Translation along z, file units.
    Zposition,
    /// Rotation about x, degrees.
    Xrotation,
    /// Rotation about y, degrees.
    Yrotation,
    /// Rotation about z, degrees.
    Zrotation,
}

impl Channel {
    /// All channels.
    pub const ALL: [Channel; 6] = [
        Channel::Xposition,
        Channel::Yposition,
        Channel::Zposition,
        Channel::Xrotation,
        Channel::Yrotation,
        Channel::Zrotation,
    ];

    /// The name as written in a BVH file (`Xrotation`).
    pub const fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }

    /// Parses a channel name, case-insensitively.
    pub fn from_name(name: &str) -> Option<Channel> {
        Channel::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
    }

    /// Whether the channel is a rotation.
    pub const fn is_rotation(self) -> bool {
        matches!(
            self,
            Channel::Xrotation | Channel::Yrotation | Channel::Zrotation
        )
    }

    /// The axis, 0 = x, 1 = y, 2 = z.
    pub const fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }
}

/// One joint of a BVH hierarchy.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    /// The name after `ROOT` or `JOINT` (words separated by one space).
    pub name: String,
    /// Index of the parent joint; `None` for a root. Parents precede their children.
    pub parent: Option<usize>,
    /// `OFFSET` from the parent joint, file units, in the parent's frame.
    pub offset: Vec3,
    /// `CHANNELS`, in file order (empty when the joint declares none).
    pub channels: Vec<Channel>,
    /// The `End Site` offset, file units, in this joint's frame.
    pub end_site: Option<Vec3>,
}

/// A parsed BVH file: the hierarchy and every frame's channel values.
///
/// Points (the output of [`Bvh::global_positions`]) are indexed as follows: point `i` below
/// [`Bvh::joints`]`.len()` is joint `i`; the End Sites follow, in joint order
/// ([`Bvh::end_site_point`] gives the index).
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    pub(super) path: PathBuf,
    pub(super) joints: Vec<BvhJoint>,
    pub(super) channel_start: Vec<usize>,
    pub(super) channel_count: usize,
    pub(super) end_site_points: Vec<Option<usize>>,
    pub(super) point_count: usize,
    pub(super) frame_time_s: f64,
    pub(super) frames: Vec<f64>,
    pub(super) frame_lines: Vec<usize>,
}

impl Bvh {
    /// Reads and parses a BVH file.
    pub fn load(path: &Path) -> Result<Bvh> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Bvh::parse(&text, path)
    }

    /// The file name given to [`Bvh::parse`] or [`Bvh::load`].
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The joints, parents before children.
    pub fn joints(&self) -> &[BvhJoint] {
        &self.joints
    }

    /// Index of the joint called `name`: an exact match, else a case-insensitive one.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name).or_else(|| {
            self.joints
                .iter()
                .position(|j| j.name.eq_ignore_ascii_case(name))
        })
    }

    /// Seconds per frame (`Frame Time:`).
    pub fn frame_time_s(&self) -> f64 {
        self.frame_time_s
    }

    /// Frames per second, `1 / frame_time_s`.
    pub fn fps(&self) -> f64 {
        1.0 / self.frame_time_s
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frame_lines.len()
    }

    /// Number of channels of one frame, all joints together.
    pub fn channel_count(&self) -> usize {
        self.channel_count
    }

    /// Index of joint `joint`'s first channel within a frame.
    pub fn channel_start(&self, joint: usize) -> Option<usize> {
        self.channel_start.get(joint).copied()
    }

    /// All channel values, frame after frame (`frame_count × channel_count`).
    pub fn frames(&self) -> &[f64] {
        &self.frames
    }

    /// The channel values of one frame (0-based).
    pub fn frame(&self, frame: usize) -> Option<&[f64]> {
        let start = frame.checked_mul(self.channel_count)?;
        self.frames
            .get(start..start.checked_add(self.channel_count)?)
    }

    /// The line of the file that holds frame `frame` (0-based), for messages.
    pub fn frame_line(&self, frame: usize) -> Option<usize> {
        self.frame_lines.get(frame).copied()
    }

    /// Number of points [`Bvh::global_positions`] writes: every joint, then every End Site.
    pub fn point_count(&self) -> usize {
        self.point_count
    }

    /// The point index of joint `joint`'s End Site, if it has one.
    pub fn end_site_point(&self, joint: usize) -> Option<usize> {
        self.end_site_points.get(joint).copied().flatten()
    }

    /// Positions of every joint and End Site at frame `frame` (0-based), in the file's units
    /// and axes, indexed as the [type docs](Bvh) say. Returns `false` and leaves `out` empty
    /// when the frame does not exist.
    pub fn global_positions(&self, frame: usize, out: &mut Vec<Pt3>) -> bool {
        match self.frame(frame) {
            Some(values) => {
                self.positions_into(Some(values), out);
                true
            }
            None => {
                out.clear();
                false
            }
        }
    }

    /// Positions of every joint and End Site in the rest pose (every channel zero), as
    /// [`Bvh::global_positions`].
    pub fn rest_positions(&self, out: &mut Vec<Pt3>) {
        self.positions_into(None, out);
    }

    fn positions_into(&self, values: Option<&[f64]>, out: &mut Vec<Pt3>) {
        out.clear();
        out.reserve(self.point_count);
        let mut world_rot: Vec<Rot3> = Vec::with_capacity(self.joints.len());
        for (i, joint) in self.joints.iter().enumerate() {
            let mut t = joint.offset;
            let mut r = Rot3::identity();
            if let Some(values) = values {
                let start = self.channel_start.get(i).copied().unwrap_or(0);
                for (k, channel) in joint.channels.iter().enumerate() {
                    let v = values.get(start + k).copied().unwrap_or(0.0);
                    let axis = channel.axis();
                    if channel.is_rotation() {
                        let a = v.to_radians();
                        r *= match axis {
                            0 => Rot3::from_axis_angle(&Vec3::x_axis(), a),
                            1 => Rot3::from_axis_angle(&Vec3::y_axis(), a),
                            _ => Rot3::from_axis_angle(&Vec3::z_axis(), a),
                        };
                    } else {
                        t[axis] += v;
                    }
                }
            }
            let (parent_rot, parent_pos) = match joint.parent {
                Some(p) => (
                    world_rot.get(p).copied().unwrap_or_else(Rot3::identity),
                    out.get(p).copied().unwrap_or_else(Pt3::origin),
                ),
                None => (Rot3::identity(), Pt3::origin()),
            };
            out.push(parent_pos + parent_rot * t);
            world_rot.push(parent_rot * r);
        }
        for (i, joint) in self.joints.iter().enumerate() {
            if let (Some(site), Some(rot), Some(pos)) =
                (joint.end_site, world_rot.get(i), out.get(i).copied())
            {
                out.push(pos + rot * site);
            }
        }
    }
}
