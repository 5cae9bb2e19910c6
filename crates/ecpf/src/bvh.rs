//! BVH motion capture: a parser for general skeletons, the conversion to the sequence format's
//! world (metres, z up, the ground at z = 0), the mapping of a skeleton's joints onto our 15 and
//! the body states and measurements that reproduce the take with our [`BodyModel`].
//!
//! # Pipeline
//!
//! 1. [`Bvh::parse`] / [`Bvh::load`] read the file: `HIERARCHY` (`ROOT`, `JOINT`, `End Site`,
//!    `OFFSET`, `CHANNELS`) and `MOTION` (`Frames:`, `Frame Time:`, one line per frame).
//! 2. [`Bvh::global_positions`] runs the skeleton's forward kinematics for one frame, in the
//!    file's own units and axes.
//! 3. A [`JointMap`] says which points of the skeleton are our 15 joints ([`JointMap::cmu`] for
//!    the CMU skeletons, [`JointMap::generic`] for common names, [`JointMap::parse`] for an
//!    explicit `ours=theirs,…` list).
//! 4. [`BvhImport`] fixes or detects the units and the up axis; [`bvh_import`] /
//!    [`bvh_joints`] give our joints per frame in the format's world, [`bvh_states`] the body
//!    states by inverse kinematics and [`body_shape_from_bvh`] the subject's measurements.
//!
//! # Forward kinematics
//!
//! Each joint's local transform is `translate(offset + position channels) · rotation`, where the
//! rotation is the product of the per-channel axis rotations *in channel order* (so
//! `CHANNELS 3 Zrotation Xrotation Yrotation` is `Rz·Rx·Ry`), angles in degrees, right-handed.
//! A joint's world transform is its parent's world transform times its local one; an End Site
//! is its joint's world transform applied to the End Site's offset.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use ecpf_core::{BodyModel, BodyShape, BodyState, JOINT_COUNT, Joint, Pt3, Real, Rot3, Vec3};
use nalgebra::Matrix3;

use crate::error::{Error, Result};
use crate::source::Joints;

/// Metres per CMU unit: CMU's ASF/AMC lengths are inches × 0.45, so one unit is
/// `0.0254 / 0.45` m ≈ 0.056444 m. The BVH conversions of the CMU database keep these units
/// (the thigh of subject 131 is 7.29 units = 0.411 m, the hip-to-ankle leg 14.2 units = 0.80 m).
pub const CMU_M_PER_UNIT: f64 = 0.0254 / 0.45;

/// The unit candidates of the scale detection: (metres per unit, name).
pub const SCALE_CANDIDATES: [(f64, &str); 5] = [
    (1.0, "m"),
    (0.01, "cm"),
    (0.0254, "inch"),
    (0.001, "mm"),
    (CMU_M_PER_UNIT, "CMU unit (inch / 0.45)"),
];

/// The head-to-ankle distance the scale detection aims at, m: an adult of about 1.7 m stature
/// less the ankle height.
pub const NOMINAL_HEAD_TO_ANKLE_M: f64 = 1.6;

/// The head-to-ankle distances the scale detection accepts, m; outside them it asks for the
/// scale instead of guessing.
pub const PLAUSIBLE_HEAD_TO_ANKLE_M: (f64, f64) = (0.8, 2.4);

/// When the lowest point of the skeleton over the whole take is within this distance of the
/// BVH's ground plane (m), the mocap's origin is taken as already on the ground and kept.
pub const GROUND_TOLERANCE_M: f64 = 0.05;

/// Relative tolerance of [`frame_step_for`] on the ratio of the two frame rates.
pub const FPS_RATIO_TOLERANCE: f64 = 2e-3;

// ---------------------------------------------------------------------------------------------
// The parsed file
// ---------------------------------------------------------------------------------------------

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
    path: PathBuf,
    joints: Vec<BvhJoint>,
    channel_start: Vec<usize>,
    channel_count: usize,
    end_site_points: Vec<Option<usize>>,
    point_count: usize,
    frame_time_s: f64,
    frames: Vec<f64>,
    frame_lines: Vec<usize>,
}

fn invalid(path: &Path, line: usize, message: impl Into<String>) -> Error {
    Error::Invalid {
        path: path.to_path_buf(),
        location: format!("line {line}"),
        message: message.into(),
    }
}

fn parse_number(path: &Path, line: usize, token: &str, what: &str) -> Result<f64> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(invalid(
            path,
            line,
            format!("{what}: `{token}` is not a finite number"),
        )),
        Err(_) => Err(invalid(
            path,
            line,
            format!("{what}: expected a number, found `{token}`"),
        )),
    }
}

/// Splits the text into lines and whitespace-separated tokens, remembering line numbers.
struct Lexer<'a> {
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: Vec<&'a str>,
    pos: usize,
    line: usize,
}

impl<'a> Lexer<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            lines: text.lines().enumerate(),
            current: Vec::new(),
            pos: 0,
            line: 1,
        }
    }

    fn next_token(&mut self) -> Option<(usize, &'a str)> {
        loop {
            if let Some(&t) = self.current.get(self.pos) {
                self.pos += 1;
                return Some((self.line, t));
            }
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            self.current = l.split_whitespace().collect();
            self.pos = 0;
        }
    }

    /// The tokens left on the current line, consumed.
    fn rest_of_line(&mut self) -> Vec<&'a str> {
        let rest = self.current.get(self.pos..).unwrap_or(&[]).to_vec();
        self.pos = self.current.len();
        rest
    }

    /// The next raw line after the current one.
    fn next_line(&mut self) -> Option<(usize, &'a str)> {
        self.current.clear();
        self.pos = 0;
        let (i, l) = self.lines.next()?;
        self.line = i + 1;
        Some((self.line, l))
    }

    /// The next line holding anything but whitespace, its tokens joined by single spaces.
    fn next_nonblank_line(&mut self) -> Option<(usize, String)> {
        loop {
            let (line, raw) = self.next_line()?;
            let joined = raw.split_whitespace().collect::<Vec<_>>().join(" ");
            if !joined.is_empty() {
                return Some((line, joined));
            }
        }
    }
}

/// `"Frames: 12"` with key `frames` gives `Some("12")`; keys compare case-insensitively and the
/// colon may stand apart or be missing.
fn header_value<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let head = line.get(..key.len())?;
    if !head.eq_ignore_ascii_case(key) {
        return None;
    }
    let rest = line.get(key.len()..)?.trim_start();
    let rest = rest.strip_prefix(':').unwrap_or(rest).trim();
    Some(rest)
}

fn keyword(token: &str, word: &str) -> bool {
    token.eq_ignore_ascii_case(word)
}

impl Bvh {
    /// Parses BVH text. `path_for_errors` names the file in every error; errors also give the
    /// line and what was expected. CRLF line ends, tabs and extra whitespace are accepted, and
    /// keywords and channel names compare case-insensitively.
    ///
    /// Refused: an empty or truncated file, unknown keywords, a joint without `OFFSET`, a
    /// `CHANNELS` count other than 3 or 6 or an unknown or repeated channel name, unbalanced
    /// braces, a hierarchy without channels, a `Frames:` that is not a whole number, a
    /// `Frame Time:` that is not positive, a frame line with more or fewer values than the
    /// channels, non-numeric or non-finite values, and fewer or more frame lines than `Frames:`
    /// declares. Memory is reserved by the file's size, never by the declared frame count.
    pub fn parse(text: &str, path_for_errors: &Path) -> Result<Bvh> {
        let path = path_for_errors;
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lex = Lexer::new(text);
        match lex.next_token() {
            None => {
                return Err(invalid(path, lex.line, "empty file: expected `HIERARCHY`"));
            }
            Some((line, t)) if !keyword(t, "HIERARCHY") => {
                return Err(invalid(
                    path,
                    line,
                    format!("expected `HIERARCHY` at the start of a BVH file, found `{t}`"),
                ));
            }
            Some(_) => {}
        }

        let mut joints: Vec<BvhJoint> = Vec::new();
        let mut has_offset: Vec<bool> = Vec::new();
        let mut has_channels: Vec<bool> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
        let mut expect_open: Option<usize> = None;
        let motion_line = loop {
            let Some((line, tok)) = lex.next_token() else {
                let msg = match stack.last() {
                    Some(&j) => format!(
                        "file ends inside joint `{}`: missing `}}` or truncated hierarchy",
                        joints[j].name
                    ),
                    None if joints.is_empty() => "file ends before any `ROOT`".to_string(),
                    None => "file ends before `MOTION`: truncated file".to_string(),
                };
                return Err(invalid(path, lex.line, msg));
            };
            if let Some(j) = expect_open.take() {
                if tok == "{" {
                    continue;
                }
                return Err(invalid(
                    path,
                    line,
                    format!(
                        "expected `{{` to open joint `{}`, found `{tok}`",
                        joints[j].name
                    ),
                ));
            }
            if keyword(tok, "ROOT") || keyword(tok, "JOINT") {
                let is_root = keyword(tok, "ROOT");
                if is_root {
                    if let Some(&j) = stack.last() {
                        return Err(invalid(
                            path,
                            line,
                            format!("`ROOT` inside joint `{}`: missing `}}`", joints[j].name),
                        ));
                    }
                } else if stack.is_empty() {
                    return Err(invalid(path, line, "`JOINT` outside any `ROOT`"));
                }
                let mut words = lex.rest_of_line();
                let opened = words.last() == Some(&"{");
                if opened {
                    words.pop();
                }
                if words.is_empty() {
                    return Err(invalid(
                        path,
                        line,
                        format!("`{tok}` without a name: expected `{tok} name`"),
                    ));
                }
                let index = joints.len();
                joints.push(BvhJoint {
                    name: words.join(" "),
                    parent: stack.last().copied(),
                    offset: Vec3::zeros(),
                    channels: Vec::new(),
                    end_site: None,
                });
                has_offset.push(false);
                has_channels.push(false);
                stack.push(index);
                if !opened {
                    expect_open = Some(index);
                }
            } else if keyword(tok, "End") {
                let Some(&j) = stack.last() else {
                    return Err(invalid(path, line, "`End Site` outside any joint"));
                };
                match lex.next_token() {
                    Some((_, t)) if keyword(t, "Site") => {}
                    Some((l, t)) => {
                        return Err(invalid(
                            path,
                            l,
                            format!("expected `Site` after `End`, found `{t}`"),
                        ));
                    }
                    None => {
                        return Err(invalid(
                            path,
                            lex.line,
                            "file ends inside `End Site`: truncated hierarchy",
                        ));
                    }
                }
                if joints[j].end_site.is_some() {
                    return Err(invalid(
                        path,
                        line,
                        format!("joint `{}` has a second `End Site`", joints[j].name),
                    ));
                }
                let expect = |lex: &mut Lexer, word: &str| -> Result<()> {
                    match lex.next_token() {
                        Some((_, t)) if keyword(t, word) => Ok(()),
                        Some((l, t)) => Err(invalid(
                            path,
                            l,
                            format!(
                                "expected `{word}` in the `End Site` of joint `{}`, found `{t}`",
                                joints[j].name
                            ),
                        )),
                        None => Err(invalid(
                            path,
                            lex.line,
                            format!(
                                "file ends inside the `End Site` of joint `{}`: truncated \
                                 hierarchy",
                                joints[j].name
                            ),
                        )),
                    }
                };
                expect(&mut lex, "{")?;
                expect(&mut lex, "OFFSET")?;
                let offset = read_vec3(&mut lex, path, "End Site OFFSET")?;
                expect(&mut lex, "}")?;
                joints[j].end_site = Some(offset);
            } else if keyword(tok, "OFFSET") {
                let Some(&j) = stack.last() else {
                    return Err(invalid(path, line, "`OFFSET` outside any joint"));
                };
                if has_offset[j] {
                    return Err(invalid(
                        path,
                        line,
                        format!("joint `{}` has a second `OFFSET`", joints[j].name),
                    ));
                }
                joints[j].offset = read_vec3(&mut lex, path, "OFFSET")?;
                has_offset[j] = true;
            } else if keyword(tok, "CHANNELS") {
                let Some(&j) = stack.last() else {
                    return Err(invalid(path, line, "`CHANNELS` outside any joint"));
                };
                if has_channels[j] {
                    return Err(invalid(
                        path,
                        line,
                        format!("joint `{}` has a second `CHANNELS`", joints[j].name),
                    ));
                }
                let Some((l, count)) = lex.next_token() else {
                    return Err(invalid(
                        path,
                        lex.line,
                        "file ends after `CHANNELS`: truncated hierarchy",
                    ));
                };
                let n = match count.parse::<usize>() {
                    Ok(n @ (3 | 6)) => n,
                    _ => {
                        return Err(invalid(
                            path,
                            l,
                            format!(
                                "`CHANNELS {count}` of joint `{}`: expected 3 or 6 channels",
                                joints[j].name
                            ),
                        ));
                    }
                };
                let mut channels = Vec::with_capacity(n);
                for _ in 0..n {
                    let Some((l, name)) = lex.next_token() else {
                        return Err(invalid(
                            path,
                            lex.line,
                            "file ends inside `CHANNELS`: truncated hierarchy",
                        ));
                    };
                    let Some(channel) = Channel::from_name(name) else {
                        return Err(invalid(
                            path,
                            l,
                            format!(
                                "unknown channel `{name}` of joint `{}` (`CHANNELS {n}` \
                                 expects {n} of Xposition, Yposition, Zposition, Xrotation, \
                                 Yrotation, Zrotation)",
                                joints[j].name
                            ),
                        ));
                    };
                    if channels.contains(&channel) {
                        return Err(invalid(
                            path,
                            l,
                            format!("channel `{name}` repeated in joint `{}`", joints[j].name),
                        ));
                    }
                    channels.push(channel);
                }
                joints[j].channels = channels;
                has_channels[j] = true;
            } else if tok == "}" {
                let Some(j) = stack.pop() else {
                    return Err(invalid(path, line, "unmatched `}`: no joint is open here"));
                };
                if !has_offset[j] {
                    return Err(invalid(
                        path,
                        line,
                        format!("joint `{}` closes without an `OFFSET`", joints[j].name),
                    ));
                }
            } else if keyword(tok, "MOTION") {
                if let Some(&j) = stack.last() {
                    return Err(invalid(
                        path,
                        line,
                        format!(
                            "`MOTION` inside joint `{}`: missing `}}` in the hierarchy",
                            joints[j].name
                        ),
                    ));
                }
                if joints.is_empty() {
                    return Err(invalid(path, line, "`MOTION` before any `ROOT`"));
                }
                let rest = lex.rest_of_line();
                if let Some(t) = rest.first() {
                    return Err(invalid(
                        path,
                        line,
                        format!("unexpected `{t}` after `MOTION`"),
                    ));
                }
                break line;
            } else {
                let expected = if stack.is_empty() {
                    "`ROOT` or `MOTION`"
                } else {
                    "`JOINT`, `End Site`, `OFFSET`, `CHANNELS` or `}`"
                };
                return Err(invalid(
                    path,
                    line,
                    format!("unknown keyword `{tok}`: expected {expected}"),
                ));
            }
        };

        let mut channel_start = Vec::with_capacity(joints.len());
        let mut channel_count = 0usize;
        let mut end_site_points = Vec::with_capacity(joints.len());
        let mut point_count = joints.len();
        for joint in &joints {
            channel_start.push(channel_count);
            channel_count += joint.channels.len();
            end_site_points.push(joint.end_site.map(|_| {
                point_count += 1;
                point_count - 1
            }));
        }
        if channel_count == 0 {
            return Err(invalid(
                path,
                motion_line,
                "the hierarchy declares no `CHANNELS`: nothing can move",
            ));
        }

        let Some((frames_line, header)) = lex.next_nonblank_line() else {
            return Err(invalid(
                path,
                lex.line,
                "file ends after `MOTION`: expected `Frames: N`",
            ));
        };
        let declared = header_value(&header, "frames")
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| {
                invalid(
                    path,
                    frames_line,
                    format!("expected `Frames: N` with a whole number N, found `{header}`"),
                )
            })?;
        let Some((time_line, header)) = lex.next_nonblank_line() else {
            return Err(invalid(
                path,
                lex.line,
                "file ends after `Frames:`: expected `Frame Time: seconds`",
            ));
        };
        let frame_time_s = match header_value(&header, "frame time") {
            Some(v) => parse_number(path, time_line, v, "Frame Time")?,
            None => {
                return Err(invalid(
                    path,
                    time_line,
                    format!("expected `Frame Time: seconds`, found `{header}`"),
                ));
            }
        };
        if frame_time_s <= 0.0 {
            return Err(invalid(
                path,
                time_line,
                format!("`Frame Time: {frame_time_s}`: expected a positive number of seconds"),
            ));
        }

        // Every value takes at least two bytes of the file (a digit and a separator), so the
        // file's size bounds what can be stored whatever `Frames:` claims.
        let max_frames = text.len() / (2 * channel_count) + 1;
        let reserve = usize::try_from(declared)
            .unwrap_or(usize::MAX)
            .min(max_frames);
        let mut frames = Vec::with_capacity(reserve.saturating_mul(channel_count));
        let mut frame_lines = Vec::with_capacity(reserve);
        let mut read: u64 = 0;
        while let Some((line, raw)) = lex.next_line() {
            let found = raw.split_whitespace().count();
            if found == 0 {
                continue;
            }
            if read == declared {
                return Err(invalid(
                    path,
                    line,
                    format!(
                        "more frame lines than the {declared} that `Frames:` declares at line \
                         {frames_line}"
                    ),
                ));
            }
            if found != channel_count {
                return Err(invalid(
                    path,
                    line,
                    format!(
                        "frame {} has {found} values, expected {channel_count} (one per \
                         channel of the hierarchy)",
                        read + 1
                    ),
                ));
            }
            for (k, token) in raw.split_whitespace().enumerate() {
                match token.parse::<f64>() {
                    Ok(v) if v.is_finite() => frames.push(v),
                    parsed => {
                        let label = channel_label(&joints, &channel_start, k);
                        let what = if parsed.is_ok() {
                            "is not a finite number"
                        } else {
                            "is not a number"
                        };
                        return Err(invalid(
                            path,
                            line,
                            format!(
                                "frame {}, value {} ({label}): `{token}` {what}",
                                read + 1,
                                k + 1
                            ),
                        ));
                    }
                }
            }
            frame_lines.push(line);
            read += 1;
        }
        if read < declared {
            return Err(invalid(
                path,
                lex.line,
                format!(
                    "file ends after {read} frames, but `Frames:` at line {frames_line} declares \
                     {declared}: fewer frames than declared (truncated file?)"
                ),
            ));
        }
        Ok(Bvh {
            path: path.to_path_buf(),
            joints,
            channel_start,
            channel_count,
            end_site_points,
            point_count,
            frame_time_s,
            frames,
            frame_lines,
        })
    }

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

fn read_vec3(lex: &mut Lexer, path: &Path, what: &str) -> Result<Vec3> {
    let mut v = Vec3::zeros();
    for k in 0..3 {
        let Some((line, t)) = lex.next_token() else {
            return Err(invalid(
                path,
                lex.line,
                format!("file ends inside {what}: expected 3 numbers"),
            ));
        };
        v[k] = parse_number(path, line, t, what)?;
    }
    Ok(v)
}

fn channel_label(joints: &[BvhJoint], channel_start: &[usize], value: usize) -> String {
    for (j, joint) in joints.iter().enumerate() {
        let start = channel_start.get(j).copied().unwrap_or(0);
        if (start..start + joint.channels.len()).contains(&value)
            && let Some(c) = joint.channels.get(value - start)
        {
            return format!("{} {}", joint.name, c.name());
        }
    }
    "channel".to_string()
}

// ---------------------------------------------------------------------------------------------
// Units and axes
// ---------------------------------------------------------------------------------------------

/// A BVH file's up axis (the direction from the feet to the head).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// +x is up.
    X,
    /// +y is up (CMU and most BVH files).
    Y,
    /// +z is up.
    Z,
    /// −x is up.
    NegX,
    /// −y is up.
    NegY,
    /// −z is up.
    NegZ,
}

impl Axis {
    /// The name accepted by [`Axis::from_str`]: `x`, `y`, `z`, `-x`, `-y`, `-z`.
    pub const fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Z => "z",
            Axis::NegX => "-x",
            Axis::NegY => "-y",
            Axis::NegZ => "-z",
        }
    }

    /// The unit vector of the axis in the file's coordinates.
    pub fn vector(self) -> Vec3 {
        match self {
            Axis::X => Vec3::x(),
            Axis::Y => Vec3::y(),
            Axis::Z => Vec3::z(),
            Axis::NegX => -Vec3::x(),
            Axis::NegY => -Vec3::y(),
            Axis::NegZ => -Vec3::z(),
        }
    }

    /// The proper rotation (determinant +1, so handedness is kept) from the file's axes to the
    /// format's z-up world that takes this axis to +z:
    ///
    /// | up | `(x, y, z)` becomes |
    /// | --- | --- |
    /// | `y` | `(x, −z, y)` (a quarter turn about x) |
    /// | `z` | `(x, y, z)` |
    /// | `x` | `(y, z, x)` |
    /// | `-y` | `(x, z, −y)` |
    /// | `-z` | `(x, −y, −z)` |
    /// | `-x` | `(z, y, −x)` |
    pub fn to_z_up(self) -> Rot3 {
        #[rustfmt::skip]
        let m = match self {
            Axis::Z => Matrix3::identity(),
            Axis::Y => Matrix3::new(1.0, 0.0, 0.0,  0.0, 0.0, -1.0,  0.0, 1.0, 0.0),
            Axis::X => Matrix3::new(0.0, 1.0, 0.0,  0.0, 0.0, 1.0,  1.0, 0.0, 0.0),
            Axis::NegY => Matrix3::new(1.0, 0.0, 0.0,  0.0, 0.0, 1.0,  0.0, -1.0, 0.0),
            Axis::NegZ => Matrix3::new(1.0, 0.0, 0.0,  0.0, -1.0, 0.0,  0.0, 0.0, -1.0),
            Axis::NegX => Matrix3::new(0.0, 0.0, 1.0,  0.0, 1.0, 0.0,  -1.0, 0.0, 0.0),
        };
        Rot3::from_matrix_unchecked(m)
    }
}

impl fmt::Display for Axis {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Axis {
    type Err = Error;

    /// Parses `x`, `y`, `z`, `+x`, `-x`, … (case-insensitive).
    fn from_str(s: &str) -> Result<Axis> {
        let t = s.trim().to_ascii_lowercase();
        let t = t.strip_prefix('+').unwrap_or(&t);
        match t {
            "x" => Ok(Axis::X),
            "y" => Ok(Axis::Y),
            "z" => Ok(Axis::Z),
            "-x" => Ok(Axis::NegX),
            "-y" => Ok(Axis::NegY),
            "-z" => Ok(Axis::NegZ),
            _ => Err(Error::Argument {
                name: "up axis",
                value: s.to_string(),
                expected: "one of x, y, z, -x, -y, -z".to_string(),
            }),
        }
    }
}

/// How to bring a BVH take into the format's world. Each field is detected when `None`.
///
/// - **Up axis**: the coordinate axis (with its sign) nearest to the mean over the take of the
///   vector from the midpoint of the mapped ankles to the mapped head (the rest pose when the
///   file has no frames). CMU: `y`.
/// - **Scale**: the candidate of [`SCALE_CANDIDATES`] (m, cm, inch, mm, CMU unit) that brings
///   the head-to-ankle distance of the rest skeleton (every channel zero) nearest, in ratio, to
///   [`NOMINAL_HEAD_TO_ANKLE_M`]; when even the best one gives a distance outside
///   [`PLAUSIBLE_HEAD_TO_ANKLE_M`] the import fails and asks for the scale. CMU:
///   [`CMU_M_PER_UNIT`] (subject 131's rest skeleton measures 1.35 m head to ankle with it,
///   0.60 m in inches).
/// - **Ground**: after scaling and turning, the lowest point of the whole skeleton (every
///   joint and End Site) over the take is found. Within [`GROUND_TOLERANCE_M`] of z = 0 the
///   mocap's own origin is kept (it is already at ground level, as CMU's is); otherwise the
///   take is shifted down (or up) by that height, so its lowest point touches z = 0.
///   Horizontal coordinates are kept as recorded.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BvhImport {
    /// Metres per file unit; `None` detects it.
    pub scale_m_per_unit: Option<f64>,
    /// The file's up axis; `None` detects it.
    pub up_axis: Option<Axis>,
}

/// The units, axes and ground shift of one imported take, as given or detected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResolvedImport {
    /// Metres per file unit.
    pub scale_m_per_unit: f64,
    /// The file's up axis.
    pub up_axis: Axis,
    /// Subtracted from every z after scaling and turning, m (0 when the mocap's origin is
    /// already on the ground).
    pub ground_shift_m: f64,
    /// Head-to-ankle distance of the rest skeleton, m, with this scale.
    pub rest_head_to_ankle_m: f64,
}

impl ResolvedImport {
    /// A point in the file's units and axes, in the format's world (metres, z up, ground at 0).
    pub fn to_world(&self, p: &Pt3) -> Pt3 {
        let q = self.up_axis.to_z_up() * (p.coords * self.scale_m_per_unit);
        Pt3::new(q.x, q.y, q.z - self.ground_shift_m)
    }
}

/// A BVH take in the format's world: what [`bvh_import`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhTake {
    /// The units, axes and ground shift used.
    pub import: ResolvedImport,
    /// Which skeleton points our joints came from.
    pub map: ResolvedMap,
    /// Our 15 joints per frame, world metres, z up.
    pub joints: Vec<Joints>,
}

fn head_to_ankles(j: &Joints) -> Vec3 {
    let ankles = (j[Joint::LAnkle.index()].coords + j[Joint::RAnkle.index()].coords) * 0.5;
    j[Joint::Head.index()].coords - ankles
}

/// Imports a take: maps its joints, resolves the units, up axis and ground as [`BvhImport`]
/// documents and converts every frame to our 15 joints in the format's world.
pub fn bvh_import(bvh: &Bvh, import: &BvhImport, map: &JointMap) -> Result<BvhTake> {
    let path = bvh.path();
    let resolved_map = map.resolve(bvh)?;
    let mut points = Vec::with_capacity(bvh.point_count());
    bvh.rest_positions(&mut points);
    let rest = resolved_map.joints(&points);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut extend = |points: &[Pt3]| {
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    };
    let mut raw: Vec<Joints> = Vec::with_capacity(bvh.frame_count());
    let mut up_sum = Vec3::zeros();
    for frame in 0..bvh.frame_count() {
        bvh.global_positions(frame, &mut points);
        let j = resolved_map.joints(&points);
        up_sum += head_to_ankles(&j);
        raw.push(j);
        extend(&points);
    }
    if bvh.frame_count() == 0 {
        bvh.rest_positions(&mut points);
        extend(&points);
        up_sum = head_to_ankles(&rest);
    }

    let up_axis = match import.up_axis {
        Some(axis) => axis,
        None => {
            let k = up_sum.iamax();
            if !(up_sum.iter().all(|v| v.is_finite()) && up_sum[k].abs() > 0.0) {
                return Err(Error::Invalid {
                    path: path.to_path_buf(),
                    location: "HIERARCHY".to_string(),
                    message: "cannot detect the up axis: the mapped head and ankles coincide; \
                              give the up axis"
                        .to_string(),
                });
            }
            match (k, up_sum[k] > 0.0) {
                (0, true) => Axis::X,
                (1, true) => Axis::Y,
                (2, true) => Axis::Z,
                (0, false) => Axis::NegX,
                (1, false) => Axis::NegY,
                _ => Axis::NegZ,
            }
        }
    };

    let rest_height_units = head_to_ankles(&rest).norm();
    let scale_m_per_unit = match import.scale_m_per_unit {
        Some(s) if s.is_finite() && s > 0.0 => s,
        Some(s) => {
            return Err(Error::Argument {
                name: "BVH scale",
                value: s.to_string(),
                expected: "a positive number of metres per file unit".to_string(),
            });
        }
        None => detect_scale(path, rest_height_units)?,
    };

    let up = up_axis.vector();
    let k = up.iamax();
    let lowest_units = if up[k] > 0.0 { lo[k] } else { -hi[k] };
    let lowest_m = lowest_units * scale_m_per_unit;
    let ground_shift_m = if !lowest_m.is_finite() || lowest_m.abs() <= GROUND_TOLERANCE_M {
        0.0
    } else {
        lowest_m
    };
    let resolved = ResolvedImport {
        scale_m_per_unit,
        up_axis,
        ground_shift_m,
        rest_head_to_ankle_m: rest_height_units * scale_m_per_unit,
    };
    let joints = raw
        .iter()
        .map(|j| j.map(|p| resolved.to_world(&p)))
        .collect();
    Ok(BvhTake {
        import: resolved,
        map: resolved_map,
        joints,
    })
}

fn detect_scale(path: &Path, rest_height_units: f64) -> Result<f64> {
    let mut best: Option<(f64, f64)> = None;
    for (scale, _) in SCALE_CANDIDATES {
        let miss = (rest_height_units * scale / NOMINAL_HEAD_TO_ANKLE_M)
            .ln()
            .abs();
        if miss.is_finite() && best.is_none_or(|(_, m)| miss < m) {
            best = Some((scale, miss));
        }
    }
    let (lo, hi) = PLAUSIBLE_HEAD_TO_ANKLE_M;
    match best {
        Some((scale, _)) if (lo..=hi).contains(&(rest_height_units * scale)) => Ok(scale),
        _ => Err(Error::Invalid {
            path: path.to_path_buf(),
            location: "HIERARCHY".to_string(),
            message: format!(
                "cannot tell the units: the rest skeleton measures {rest_height_units} units \
                 from the ankles to the head, which is not {lo}–{hi} m in m, cm, inches, mm \
                 or CMU units; give the scale in metres per unit"
            ),
        }),
    }
}

/// Our 15 joints per frame, in world metres, z up, ground at z = 0 ([`bvh_import`]'s joints).
pub fn bvh_joints(bvh: &Bvh, import: &BvhImport, map: &JointMap) -> Result<Vec<Joints>> {
    Ok(bvh_import(bvh, import, map)?.joints)
}

/// Body states that reproduce the take: [`BodyModel::inverse_kinematics`] frame by frame, each
/// frame falling back on the previous state (the zero state for the first), so that
/// unobservable twists stay continuous. A frame whose mapped joints are degenerate (coincident)
/// is an error naming its line.
pub fn bvh_states(
    bvh: &Bvh,
    import: &BvhImport,
    map: &JointMap,
    model: &BodyModel,
) -> Result<Vec<BodyState>> {
    let joints = bvh_joints(bvh, import, map)?;
    let mut states = Vec::with_capacity(joints.len());
    let mut previous = BodyState::zeros();
    for (frame, j) in joints.iter().enumerate() {
        let Some(state) = model.inverse_kinematics(j, &previous) else {
            return Err(invalid(
                bvh.path(),
                bvh.frame_line(frame).unwrap_or(0),
                format!(
                    "frame {}: the mapped joints coincide, so no body state fits them",
                    frame + 1
                ),
            ));
        };
        states.push(state);
        previous = state;
    }
    Ok(states)
}

/// The subject's measurements from joints: each segment length and the shoulder and hip widths
/// as the mean over the frames (left and right averaged), so that [`BodyModel`] with this shape
/// reproduces the joints as closely as a rigid torso can. Radii keep their defaults. No frames
/// (or only non-finite ones) give the default shape.
pub fn body_shape_from_joints(frames: &[Joints]) -> BodyShape {
    let pairs: [&[(Joint, Joint)]; 8] = [
        &[(Joint::Pelvis, Joint::Thorax)],
        &[(Joint::Thorax, Joint::Head)],
        &[
            (Joint::LShoulder, Joint::LElbow),
            (Joint::RShoulder, Joint::RElbow),
        ],
        &[
            (Joint::LElbow, Joint::LWrist),
            (Joint::RElbow, Joint::RWrist),
        ],
        &[(Joint::LHip, Joint::LKnee), (Joint::RHip, Joint::RKnee)],
        &[(Joint::LKnee, Joint::LAnkle), (Joint::RKnee, Joint::RAnkle)],
        &[(Joint::LShoulder, Joint::RShoulder)],
        &[(Joint::LHip, Joint::RHip)],
    ];
    let mut sums = [0.0; 8];
    let mut count = 0usize;
    for j in frames {
        let mut lengths = [0.0; 8];
        for (value, list) in lengths.iter_mut().zip(&pairs) {
            *value = list
                .iter()
                .map(|(a, b)| (j[a.index()] - j[b.index()]).norm())
                .sum::<Real>()
                / list.len() as Real;
        }
        if lengths.iter().all(|v| v.is_finite()) {
            for (s, v) in sums.iter_mut().zip(lengths) {
                *s += v;
            }
            count += 1;
        }
    }
    let mut shape = BodyShape::default();
    if count == 0 {
        return shape;
    }
    let m = sums.map(|s| s / count as Real);
    shape.lengths_m.torso = m[0];
    shape.lengths_m.head = m[1];
    shape.lengths_m.upper_arm = m[2];
    shape.lengths_m.lower_arm = m[3];
    shape.lengths_m.thigh = m[4];
    shape.lengths_m.calf = m[5];
    shape.shoulder_width_m = m[6];
    shape.hip_width_m = m[7];
    shape
}

/// The subject's measurements from a BVH take: [`body_shape_from_joints`] over every frame of
/// [`bvh_joints`] (the rest pose when the file has no frames). Fails when the import fails or
/// the measurements are not human ([`BodyShape::validate`]).
pub fn body_shape_from_bvh(bvh: &Bvh, import: &BvhImport, map: &JointMap) -> Result<BodyShape> {
    let take = bvh_import(bvh, import, map)?;
    let shape = if take.joints.is_empty() {
        let mut points = Vec::new();
        bvh.rest_positions(&mut points);
        let rest = take.map.joints(&points).map(|p| take.import.to_world(&p));
        body_shape_from_joints(&[rest])
    } else {
        body_shape_from_joints(&take.joints)
    };
    shape.validate().map_err(|source| Error::Core {
        path: bvh.path().to_path_buf(),
        location: "measured body".to_string(),
        source,
    })?;
    Ok(shape)
}

/// The frame step that turns `fps_source` into `fps_target` by keeping every step-th frame
/// (120 Hz → 60 Hz is 2). The ratio must be a whole number within [`FPS_RATIO_TOLERANCE`]
/// (so a `Frame Time: .0083333` file counts as 120 Hz); anything else, including a target
/// above the source, is an argument error.
pub fn frame_step_for(fps_source: f64, fps_target: f64) -> Result<usize> {
    if !(fps_source.is_finite() && fps_source > 0.0) {
        return Err(Error::Argument {
            name: "source fps",
            value: fps_source.to_string(),
            expected: "a positive frame rate in Hz".to_string(),
        });
    }
    let ratio = fps_source / fps_target;
    let step = ratio.round();
    let ok = fps_target.is_finite()
        && fps_target > 0.0
        && (1.0..=1e9).contains(&step)
        && (ratio - step).abs() <= FPS_RATIO_TOLERANCE * step;
    if !ok {
        let s = fps_source;
        return Err(Error::Argument {
            name: "fps",
            value: fps_target.to_string(),
            expected: format!(
                "the source's {s:.6} Hz divided by a whole number ({:.6}, {:.6}, {:.6}, …)",
                s,
                s / 2.0,
                s / 3.0
            ),
        });
    }
    Ok(step as usize)
}

// ---------------------------------------------------------------------------------------------
// Joint mapping
// ---------------------------------------------------------------------------------------------

/// A point of a BVH skeleton named by the user or a built-in map.
#[derive(Debug, Clone, PartialEq, Eq)]
enum PointName {
    Joint(String),
    EndSite(String),
}

impl PointName {
    fn resolve(&self, bvh: &Bvh) -> Option<usize> {
        match self {
            PointName::Joint(n) => bvh.joint_index(n),
            PointName::EndSite(n) => bvh.joint_index(n).and_then(|j| bvh.end_site_point(j)),
        }
    }

    fn describe(&self) -> String {
        match self {
            PointName::Joint(n) => n.clone(),
            PointName::EndSite(n) => format!("{n}.end"),
        }
    }
}

/// The midpoint of one or more points.
type Target = Vec<PointName>;

/// Which points of a BVH skeleton are our 15 joints.
///
/// Three kinds, which can be combined through [`JointMap::parse`]:
///
/// - [`JointMap::cmu`]: the CMU 31-joint skeleton under the names of its BVH conversions
///   (MotionBuilder-friendly `LeftUpLeg`/`LeftLeg`/`LeftFoot`/`LeftArm`/`LeftForeArm`/
///   `LeftHand`, 3ds Max-friendly `LeftHip`/`LeftKnee`/`LeftAnkle`/`LeftShoulder`/
///   `LeftElbow`/`LeftWrist`, Daz-friendly `lThigh`/`lShin`/`lFoot`/`lShldr`/`lForeArm`/
///   `lHand`, and the right side alike); the head is the `Head` joint's End Site.
/// - [`JointMap::generic`]: common names, compared after lower-casing, dropping a namespace
///   (`mixamorig:`), a `Bip01` prefix and every non-alphanumeric character, with a side
///   prefix or suffix `left`/`l`/`right`/`r` (`LeftUpLeg`, `l_hip`, `LThigh`, `Thigh_L`,
///   `Bip01 L Thigh`). Bases in order of preference: hip `upleg, upperleg, thigh, hip, femur`;
///   knee `leg, knee, shin, calf, lowerleg, loleg, tibia`; ankle `foot, ankle`; shoulder
///   `arm, uparm, upperarm, humerus, shldr, shoulder` (so `LeftShoulder` is taken only when
///   there is no `LeftArm`, i.e. when it is the humerus); elbow `forearm, elbow, lowerarm,
///   loarm, radius`; wrist `wrist, hand`; head a `HeadTop_End`/`HeadTop`/`HeadEnd`/`HeadNub`
///   joint, else the End Site of `Head`, else `Head` itself.
/// - Explicit: `ours=theirs,…` (see [`JointMap::parse`]).
///
/// In every kind `pelvis` is, unless given explicitly, the midpoint of the two hips and
/// `thorax` the midpoint of the two shoulders, as the format defines them (a skeleton's root
/// such as `Hips` usually sits above the hip line).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointMap {
    /// Alternatives per joint; the first that resolves wins.
    rules: [Vec<Target>; JOINT_COUNT],
    /// Whether a joint's rules were given explicitly (no fallback then).
    explicit: [bool; JOINT_COUNT],
    /// Whether joints without a resolving rule try the generic names.
    generic: bool,
}

impl Default for JointMap {
    /// [`JointMap::generic`].
    fn default() -> Self {
        JointMap::generic()
    }
}

/// Which of our joints a resolved [`JointMap`] found where: weighted sums of skeleton points.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedMap {
    weights: [Vec<(usize, f64)>; JOINT_COUNT],
    sources: [String; JOINT_COUNT],
}

impl ResolvedMap {
    /// Our joints from the points of [`Bvh::global_positions`] (or [`Bvh::rest_positions`])
    /// of the BVH this map was resolved for. A point index out of range gives NaN.
    pub fn joints(&self, points: &[Pt3]) -> Joints {
        std::array::from_fn(|j| {
            let mut sum = Vec3::zeros();
            for &(i, w) in &self.weights[j] {
                match points.get(i) {
                    Some(p) => sum += p.coords * w,
                    None => return Pt3::new(f64::NAN, f64::NAN, f64::NAN),
                }
            }
            Pt3::from(sum)
        })
    }

    /// What joint `joint` was mapped to, e.g. `Head.end` or `mid(LeftHip, RightHip)`.
    pub fn source(&self, joint: Joint) -> &str {
        &self.sources[joint.index()]
    }
}

const SIDED: [(Joint, bool, &[&str]); 12] = [
    (
        Joint::LHip,
        true,
        &["upleg", "upperleg", "thigh", "hip", "femur"],
    ),
    (
        Joint::RHip,
        false,
        &["upleg", "upperleg", "thigh", "hip", "femur"],
    ),
    (
        Joint::LKnee,
        true,
        &["leg", "knee", "shin", "calf", "lowerleg", "loleg", "tibia"],
    ),
    (
        Joint::RKnee,
        false,
        &["leg", "knee", "shin", "calf", "lowerleg", "loleg", "tibia"],
    ),
    (Joint::LAnkle, true, &["foot", "ankle"]),
    (Joint::RAnkle, false, &["foot", "ankle"]),
    (
        Joint::LShoulder,
        true,
        &["arm", "uparm", "upperarm", "humerus", "shldr", "shoulder"],
    ),
    (
        Joint::RShoulder,
        false,
        &["arm", "uparm", "upperarm", "humerus", "shldr", "shoulder"],
    ),
    (
        Joint::LElbow,
        true,
        &["forearm", "elbow", "lowerarm", "loarm", "radius"],
    ),
    (
        Joint::RElbow,
        false,
        &["forearm", "elbow", "lowerarm", "loarm", "radius"],
    ),
    (Joint::LWrist, true, &["wrist", "hand"]),
    (Joint::RWrist, false, &["wrist", "hand"]),
];

/// What the generic matcher looks for, for messages.
fn generic_hint(joint: Joint) -> &'static str {
    match joint {
        Joint::Pelvis => "the midpoint of the hips",
        Joint::Thorax => "the midpoint of the shoulders",
        Joint::Head => "HeadTop_End, HeadEnd or the End Site of Head",
        Joint::LShoulder => "LeftArm, LUpperArm, LeftShoulder",
        Joint::RShoulder => "RightArm, RUpperArm, RightShoulder",
        Joint::LElbow => "LeftForeArm, LeftElbow, LLowerArm",
        Joint::RElbow => "RightForeArm, RightElbow, RLowerArm",
        Joint::LWrist => "LeftWrist, LeftHand",
        Joint::RWrist => "RightWrist, RightHand",
        Joint::LHip => "LeftUpLeg, LThigh, LeftHip",
        Joint::RHip => "RightUpLeg, RThigh, RightHip",
        Joint::LKnee => "LeftLeg, LeftKnee, LShin, LCalf",
        Joint::RKnee => "RightLeg, RightKnee, RShin, RCalf",
        Joint::LAnkle => "LeftFoot, LeftAnkle",
        Joint::RAnkle => "RightFoot, RightAnkle",
    }
}

/// Lower case, no namespace, no `Bip01`/`mixamorig` prefix, alphanumerics only.
fn normalize(name: &str) -> String {
    let name = name.rsplit(':').next().unwrap_or(name);
    let mut n: String = name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_lowercase())
        .collect();
    for prefix in ["bip001", "bip01", "mixamorig"] {
        if let Some(rest) = n.strip_prefix(prefix) {
            n = rest.to_string();
            break;
        }
    }
    n
}

fn generic_candidates(joint: Joint) -> Vec<String> {
    let Some((_, left, bases)) = SIDED.iter().find(|(j, _, _)| *j == joint) else {
        return Vec::new();
    };
    let (word, letter) = if *left { ("left", "l") } else { ("right", "r") };
    bases
        .iter()
        .flat_map(|b| {
            [
                format!("{word}{b}"),
                format!("{letter}{b}"),
                format!("{b}{word}"),
                format!("{b}{letter}"),
            ]
        })
        .collect()
}

impl JointMap {
    /// The built-in map of the CMU 31-joint skeleton (see the [type docs](JointMap)); no
    /// generic fallback.
    pub fn cmu() -> JointMap {
        let j = |n: &str| vec![PointName::Joint(n.to_string())];
        let alternatives = |names: &[&str]| names.iter().map(|n| j(n)).collect::<Vec<_>>();
        let mut rules: [Vec<Target>; JOINT_COUNT] = std::array::from_fn(|_| Vec::new());
        rules[Joint::Head.index()] = vec![
            vec![PointName::EndSite("Head".to_string())],
            vec![PointName::EndSite("head".to_string())],
        ];
        for (joint, names) in [
            (Joint::LShoulder, &["LeftArm", "LeftShoulder", "lShldr"]),
            (Joint::LElbow, &["LeftForeArm", "LeftElbow", "lForeArm"]),
            (Joint::LWrist, &["LeftHand", "LeftWrist", "lHand"]),
            (Joint::RShoulder, &["RightArm", "RightShoulder", "rShldr"]),
            (Joint::RElbow, &["RightForeArm", "RightElbow", "rForeArm"]),
            (Joint::RWrist, &["RightHand", "RightWrist", "rHand"]),
            (Joint::LHip, &["LeftUpLeg", "LeftHip", "lThigh"]),
            (Joint::LKnee, &["LeftLeg", "LeftKnee", "lShin"]),
            (Joint::LAnkle, &["LeftFoot", "LeftAnkle", "lFoot"]),
            (Joint::RHip, &["RightUpLeg", "RightHip", "rThigh"]),
            (Joint::RKnee, &["RightLeg", "RightKnee", "rShin"]),
            (Joint::RAnkle, &["RightFoot", "RightAnkle", "rFoot"]),
        ] {
            rules[joint.index()] = alternatives(names);
        }
        JointMap {
            rules,
            explicit: [false; JOINT_COUNT],
            generic: false,
        }
    }

    /// The generic matcher by common names (see the [type docs](JointMap)).
    pub fn generic() -> JointMap {
        JointMap {
            rules: std::array::from_fn(|_| Vec::new()),
            explicit: [false; JOINT_COUNT],
            generic: true,
        }
    }

    /// An explicit map, `ours=theirs,ours=theirs`: `ours` is one of our joint names
    /// (`l_knee`), `theirs` a joint of the skeleton (exact name, else case-insensitive),
    /// `Name.end` for that joint's End Site, and `A+B` for the midpoint of several points
    /// (`pelvis=LeftUpLeg+RightUpLeg`). Whitespace around entries is ignored. Joints not
    /// listed fall back on the generic matcher (and `pelvis`/`thorax` on the midpoint of the
    /// hips/shoulders); a listed joint whose points are not in the skeleton is an error when
    /// the map is resolved.
    pub fn parse(text: &str) -> Result<JointMap> {
        let mut map = JointMap::generic();
        let bad = |entry: &str, expected: String| Error::Argument {
            name: "joint map",
            value: entry.to_string(),
            expected,
        };
        for entry in text.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let Some((ours, theirs)) = entry.split_once('=') else {
                return Err(bad(
                    entry,
                    "`ours=theirs`, e.g. `l_knee=LeftLeg` or `head=Head.end`".to_string(),
                ));
            };
            let ours = ours.trim();
            let Some(joint) = Joint::from_name(&ours.to_ascii_lowercase()) else {
                let names: Vec<&str> = Joint::ALL.iter().map(|j| j.name()).collect();
                return Err(bad(
                    entry,
                    format!("one of our joints on the left: {}", names.join(", ")),
                ));
            };
            if map.explicit[joint.index()] {
                return Err(bad(
                    entry,
                    format!(
                        "each of our joints once; `{}` is mapped twice",
                        joint.name()
                    ),
                ));
            }
            let mut target = Vec::new();
            for term in theirs.split('+').map(str::trim) {
                if term.is_empty() {
                    return Err(bad(
                        entry,
                        "a skeleton joint name (or `Name.end`, or `A+B`) on the right".to_string(),
                    ));
                }
                target.push(PointName::Joint(term.to_string()));
            }
            map.rules[joint.index()] = vec![target];
            map.explicit[joint.index()] = true;
        }
        Ok(map)
    }

    /// Finds every one of our joints in `bvh`'s skeleton. Fails with one error that lists each
    /// joint that could not be found and what was looked for.
    pub fn resolve(&self, bvh: &Bvh) -> Result<ResolvedMap> {
        let normalized: Vec<String> = bvh.joints().iter().map(|j| normalize(&j.name)).collect();
        let find_norm = |n: &str| normalized.iter().position(|m| m == n);
        let mut weights: [Vec<(usize, f64)>; JOINT_COUNT] = std::array::from_fn(|_| Vec::new());
        let mut sources: [String; JOINT_COUNT] = std::array::from_fn(|_| String::new());
        let mut missing: Vec<String> = Vec::new();

        // A user's `Name` may also mean `Name.end` written as a suffix.
        let resolve_term = |p: &PointName| -> Option<(usize, String)> {
            if let Some(i) = p.resolve(bvh) {
                return Some((i, p.describe()));
            }
            if let PointName::Joint(n) = p {
                let lower = n.to_ascii_lowercase();
                if let Some(stem) = lower.strip_suffix(".end") {
                    let stem = n.get(..stem.len()).unwrap_or(stem);
                    let site = PointName::EndSite(stem.to_string());
                    return site.resolve(bvh).map(|i| (i, site.describe()));
                }
            }
            None
        };
        let resolve_target = |t: &Target| -> Option<(Vec<(usize, f64)>, String)> {
            let mut points = Vec::with_capacity(t.len());
            let mut names = Vec::with_capacity(t.len());
            for p in t {
                let (i, name) = resolve_term(p)?;
                points.push(i);
                names.push(name);
            }
            if points.is_empty() {
                return None;
            }
            let w = 1.0 / points.len() as f64;
            let desc = if names.len() == 1 {
                names.concat()
            } else {
                format!("mid({})", names.join(", "))
            };
            Some((points.into_iter().map(|i| (i, w)).collect(), desc))
        };
        let describe_rules = |rules: &[Target]| -> String {
            rules
                .iter()
                .map(|t| t.iter().map(|p| p.describe()).collect::<Vec<_>>().join("+"))
                .collect::<Vec<_>>()
                .join(" or ")
        };

        for joint in Joint::ALL {
            if matches!(joint, Joint::Pelvis | Joint::Thorax) {
                continue;
            }
            let j = joint.index();
            if let Some((w, d)) = self.rules[j].iter().find_map(&resolve_target) {
                weights[j] = w;
                sources[j] = d;
                continue;
            }
            if self.generic && !self.explicit[j] {
                let found = if joint == Joint::Head {
                    ["headtopend", "headtop", "headend", "headnub", "headsite"]
                        .iter()
                        .find_map(|n| find_norm(n))
                        .or_else(|| find_norm("head").and_then(|h| bvh.end_site_point(h)))
                        .or_else(|| find_norm("head"))
                } else {
                    generic_candidates(joint).iter().find_map(|n| find_norm(n))
                };
                if let Some(i) = found {
                    weights[j] = vec![(i, 1.0)];
                    sources[j] = point_name(bvh, i);
                    continue;
                }
            }
            let mut looked = describe_rules(&self.rules[j]);
            if self.generic && !self.explicit[j] {
                if !looked.is_empty() {
                    looked.push_str(", then ");
                }
                looked.push_str(generic_hint(joint));
            }
            missing.push(format!("{} (looked for {looked})", joint.name()));
        }
        for (joint, a, b) in [
            (Joint::Pelvis, Joint::LHip, Joint::RHip),
            (Joint::Thorax, Joint::LShoulder, Joint::RShoulder),
        ] {
            let j = joint.index();
            if let Some((w, d)) = self.rules[j].iter().find_map(&resolve_target) {
                weights[j] = w;
                sources[j] = d;
                continue;
            }
            if self.explicit[j] {
                missing.push(format!(
                    "{} (looked for {})",
                    joint.name(),
                    describe_rules(&self.rules[j])
                ));
                continue;
            }
            let (wa, wb) = (&weights[a.index()], &weights[b.index()]);
            if wa.is_empty() || wb.is_empty() {
                missing.push(format!(
                    "{} (the midpoint of {} and {}, not found)",
                    joint.name(),
                    a.name(),
                    b.name()
                ));
                continue;
            }
            let w: Vec<(usize, f64)> = wa
                .iter()
                .chain(wb.iter())
                .map(|&(i, w)| (i, 0.5 * w))
                .collect();
            weights[j] = w;
            sources[j] = format!("mid({}, {})", sources[a.index()], sources[b.index()]);
        }
        if !missing.is_empty() {
            return Err(Error::Invalid {
                path: bvh.path().to_path_buf(),
                location: "HIERARCHY".to_string(),
                message: format!(
                    "cannot map our joints onto this skeleton: {}; give an explicit map such as \
                     `l_knee=LKnee,head=Head.end`",
                    missing.join("; ")
                ),
            });
        }
        Ok(ResolvedMap { weights, sources })
    }
}

/// A point's name: the joint's, or `Joint.end` for an End Site.
fn point_name(bvh: &Bvh, point: usize) -> String {
    if let Some(j) = bvh.joints().get(point) {
        return j.name.clone();
    }
    bvh.joints()
        .iter()
        .enumerate()
        .find(|(j, _)| bvh.end_site_point(*j) == Some(point))
        .map(|(_, joint)| format!("{}.end", joint.name))
        .unwrap_or_else(|| format!("point {point}"))
}
