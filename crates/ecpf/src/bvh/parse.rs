//! The BVH parser: `HIERARCHY` (`ROOT`, `JOINT`, `End Site`, `OFFSET`, `CHANNELS`) read token
//! by token with an explicit stack of open joints (so no nesting depth can exhaust the stack),
//! then `MOTION` (`Frames:`, `Frame Time:`, one line of values per frame). Every error names
//! the file and the line.

use std::path::Path;

use ecpf_core::Vec3;

use super::{Bvh, BvhJoint, Channel};
use crate::error::{Error, Result};

pub(super) fn invalid(path: &Path, line: usize, message: impl Into<String>) -> Error {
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

/// The hierarchy as it is read: the joints so far and the ones still open.
struct Hierarchy<'p> {
    path: &'p Path,
    joints: Vec<BvhJoint>,
    has_offset: Vec<bool>,
    has_channels: Vec<bool>,
    /// The open joints, innermost last.
    stack: Vec<usize>,
}

impl<'p> Hierarchy<'p> {
    fn new(path: &'p Path) -> Self {
        Self {
            path,
            joints: Vec::new(),
            has_offset: Vec::new(),
            has_channels: Vec::new(),
            stack: Vec::new(),
        }
    }

    fn err(&self, line: usize, message: impl Into<String>) -> Error {
        invalid(self.path, line, message)
    }

    /// The innermost open joint, or the error that `what` stands outside any joint.
    fn open(&self, line: usize, what: &str) -> Result<usize> {
        self.stack
            .last()
            .copied()
            .ok_or_else(|| self.err(line, format!("{what} outside any joint")))
    }

    /// Reads the whole hierarchy after `HIERARCHY`, up to and including `MOTION`; returns the
    /// line of `MOTION`.
    fn read(&mut self, lex: &mut Lexer) -> Result<usize> {
        let mut expect_open: Option<usize> = None;
        loop {
            let Some((line, tok)) = lex.next_token() else {
                let msg = match self.stack.last() {
                    Some(&j) => format!(
                        "file ends inside joint `{}`: missing `}}` or truncated hierarchy",
                        self.joints[j].name
                    ),
                    None if self.joints.is_empty() => "file ends before any `ROOT`".to_string(),
                    None => "file ends before `MOTION`: truncated file".to_string(),
                };
                return Err(self.err(lex.line, msg));
            };
            if let Some(j) = expect_open.take() {
                if tok == "{" {
                    continue;
                }
                return Err(self.err(
                    line,
                    format!(
                        "expected `{{` to open joint `{}`, found `{tok}`",
                        self.joints[j].name
                    ),
                ));
            }
            if keyword(tok, "ROOT") || keyword(tok, "JOINT") {
                expect_open = self.joint(lex, line, tok)?;
            } else if keyword(tok, "End") {
                self.end_site(lex, line)?;
            } else if keyword(tok, "OFFSET") {
                self.offset(lex, line)?;
            } else if keyword(tok, "CHANNELS") {
                self.channels(lex, line)?;
            } else if tok == "}" {
                self.close(line)?;
            } else if keyword(tok, "MOTION") {
                self.motion(lex, line)?;
                return Ok(line);
            } else {
                let expected = if self.stack.is_empty() {
                    "`ROOT` or `MOTION`"
                } else {
                    "`JOINT`, `End Site`, `OFFSET`, `CHANNELS` or `}`"
                };
                return Err(self.err(
                    line,
                    format!("unknown keyword `{tok}`: expected {expected}"),
                ));
            }
        }
    }

    /// `ROOT name` or `JOINT name`, optionally followed by `{` on the same line: opens a
    /// joint. Returns the joint when its `{` is still to come.
    fn joint(&mut self, lex: &mut Lexer, line: usize, tok: &str) -> Result<Option<usize>> {
        if keyword(tok, "ROOT") {
            if let Some(&j) = self.stack.last() {
                return Err(self.err(
                    line,
                    format!(
                        "`ROOT` inside joint `{}`: missing `}}`",
                        self.joints[j].name
                    ),
                ));
            }
        } else if self.stack.is_empty() {
            return Err(self.err(line, "`JOINT` outside any `ROOT`"));
        }
        let mut words = lex.rest_of_line();
        let opened = words.last() == Some(&"{");
        if opened {
            words.pop();
        }
        if words.is_empty() {
            return Err(self.err(
                line,
                format!("`{tok}` without a name: expected `{tok} name`"),
            ));
        }
        let index = self.joints.len();
        self.joints.push(BvhJoint {
            name: words.join(" "),
            parent: self.stack.last().copied(),
            offset: Vec3::zeros(),
            channels: Vec::new(),
            end_site: None,
        });
        self.has_offset.push(false);
        self.has_channels.push(false);
        self.stack.push(index);
        Ok((!opened).then_some(index))
    }

    /// `End Site { OFFSET x y z }` of the innermost open joint.
    fn end_site(&mut self, lex: &mut Lexer, line: usize) -> Result<()> {
        let j = self.open(line, "`End Site`")?;
        match lex.next_token() {
            Some((_, t)) if keyword(t, "Site") => {}
            Some((l, t)) => {
                return Err(self.err(l, format!("expected `Site` after `End`, found `{t}`")));
            }
            None => {
                return Err(self.err(lex.line, "file ends inside `End Site`: truncated hierarchy"));
            }
        }
        if self.joints[j].end_site.is_some() {
            return Err(self.err(
                line,
                format!("joint `{}` has a second `End Site`", self.joints[j].name),
            ));
        }
        let name = self.joints[j].name.clone();
        let expect = |lex: &mut Lexer, word: &str| -> Result<()> {
            match lex.next_token() {
                Some((_, t)) if keyword(t, word) => Ok(()),
                Some((l, t)) => Err(self.err(
                    l,
                    format!("expected `{word}` in the `End Site` of joint `{name}`, found `{t}`"),
                )),
                None => Err(self.err(
                    lex.line,
                    format!(
                        "file ends inside the `End Site` of joint `{name}`: truncated hierarchy"
                    ),
                )),
            }
        };
        expect(lex, "{")?;
        expect(lex, "OFFSET")?;
        let offset = read_vec3(lex, self.path, "End Site OFFSET")?;
        expect(lex, "}")?;
        self.joints[j].end_site = Some(offset);
        Ok(())
    }

    /// `OFFSET x y z` of the innermost open joint.
    fn offset(&mut self, lex: &mut Lexer, line: usize) -> Result<()> {
        let j = self.open(line, "`OFFSET`")?;
        if self.has_offset[j] {
            return Err(self.err(
                line,
                format!("joint `{}` has a second `OFFSET`", self.joints[j].name),
            ));
        }
        self.joints[j].offset = read_vec3(lex, self.path, "OFFSET")?;
        self.has_offset[j] = true;
        Ok(())
    }

    /// `CHANNELS n name…` (n = 3 or 6, each name once) of the innermost open joint.
    fn channels(&mut self, lex: &mut Lexer, line: usize) -> Result<()> {
        let j = self.open(line, "`CHANNELS`")?;
        let joint = self.joints[j].name.clone();
        if self.has_channels[j] {
            return Err(self.err(line, format!("joint `{joint}` has a second `CHANNELS`")));
        }
        let Some((l, count)) = lex.next_token() else {
            return Err(self.err(lex.line, "file ends after `CHANNELS`: truncated hierarchy"));
        };
        let n = match count.parse::<usize>() {
            Ok(n @ (3 | 6)) => n,
            _ => {
                return Err(self.err(
                    l,
                    format!("`CHANNELS {count}` of joint `{joint}`: expected 3 or 6 channels"),
                ));
            }
        };
        let mut channels = Vec::with_capacity(n);
        for _ in 0..n {
            let Some((l, name)) = lex.next_token() else {
                return Err(self.err(lex.line, "file ends inside `CHANNELS`: truncated hierarchy"));
            };
            let Some(channel) = Channel::from_name(name) else {
                return Err(self.err(
                    l,
                    format!(
                        "unknown channel `{name}` of joint `{joint}` (`CHANNELS {n}` expects {n} \
                         of Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation)"
                    ),
                ));
            };
            if channels.contains(&channel) {
                return Err(self.err(l, format!("channel `{name}` repeated in joint `{joint}`")));
            }
            channels.push(channel);
        }
        self.joints[j].channels = channels;
        self.has_channels[j] = true;
        Ok(())
    }

    /// `}`: closes the innermost open joint, which must have had its `OFFSET`.
    fn close(&mut self, line: usize) -> Result<()> {
        let Some(j) = self.stack.pop() else {
            return Err(self.err(line, "unmatched `}`: no joint is open here"));
        };
        if !self.has_offset[j] {
            return Err(self.err(
                line,
                format!("joint `{}` closes without an `OFFSET`", self.joints[j].name),
            ));
        }
        Ok(())
    }

    /// `MOTION`: allowed only with every joint closed, after a `ROOT`, alone on its line.
    fn motion(&mut self, lex: &mut Lexer, line: usize) -> Result<()> {
        if let Some(&j) = self.stack.last() {
            return Err(self.err(
                line,
                format!(
                    "`MOTION` inside joint `{}`: missing `}}` in the hierarchy",
                    self.joints[j].name
                ),
            ));
        }
        if self.joints.is_empty() {
            return Err(self.err(line, "`MOTION` before any `ROOT`"));
        }
        if let Some(t) = lex.rest_of_line().first() {
            return Err(self.err(line, format!("unexpected `{t}` after `MOTION`")));
        }
        Ok(())
    }
}

/// The `MOTION` section: the frame time and the frames' values.
struct Motion {
    frame_time_s: f64,
    frames: Vec<f64>,
    frame_lines: Vec<usize>,
}

/// Reads `Frames: N`, `Frame Time: s` and the N frame lines of `channel_count` values each.
/// Memory is reserved by the size of `text`, never by the declared count.
fn read_motion(
    lex: &mut Lexer,
    path: &Path,
    text: &str,
    joints: &[BvhJoint],
    channel_start: &[usize],
    channel_count: usize,
) -> Result<Motion> {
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
                    "frame {} has {found} values, expected {channel_count} (one per channel of \
                     the hierarchy)",
                    read + 1
                ),
            ));
        }
        for (k, token) in raw.split_whitespace().enumerate() {
            match token.parse::<f64>() {
                Ok(v) if v.is_finite() => frames.push(v),
                parsed => {
                    let label = channel_label(joints, channel_start, k);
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
    Ok(Motion {
        frame_time_s,
        frames,
        frame_lines,
    })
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
        let mut hierarchy = Hierarchy::new(path);
        let motion_line = hierarchy.read(&mut lex)?;
        let joints = hierarchy.joints;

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
        let motion = read_motion(&mut lex, path, text, &joints, &channel_start, channel_count)?;
        Ok(Bvh {
            path: path.to_path_buf(),
            joints,
            channel_start,
            channel_count,
            end_site_points,
            point_count,
            frame_time_s: motion.frame_time_s,
            frames: motion.frames,
            frame_lines: motion.frame_lines,
        })
    }
}
