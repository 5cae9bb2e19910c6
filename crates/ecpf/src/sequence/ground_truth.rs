//! The ground-truth CSV (`frame,joint,x,y,z`, metres): read line by line with errors that name
//! the line, for evaluation only.

use std::collections::BTreeMap;
use std::fs;
use std::io;
use std::path::Path;

use ecpf_core::{JOINT_COUNT, Joint, Pt3};

use super::GROUND_TRUTH_HEADER;
use crate::error::{Error, Result};
use crate::source::Joints;

/// Reads a ground-truth CSV (`frame,joint,x,y,z`, metres) into a map from frame number to
/// the 15 joints in format order. Every frame listed must have all 15 joints exactly once.
/// Errors name the file and the line. The file is read line by line, so only the table itself
/// (about 500 bytes per frame while it is checked) is held, never the whole text.
pub fn read_ground_truth_csv(path: &Path) -> Result<BTreeMap<i64, Joints>> {
    use std::io::BufRead;
    let file = fs::File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut table = GroundTruthTable::new(path);
    for (i, line) in io::BufReader::new(file).lines().enumerate() {
        match line {
            Ok(l) => table.row(i + 1, &l)?,
            Err(e) if e.kind() == io::ErrorKind::InvalidData => {
                return Err(Error::Invalid {
                    path: path.to_path_buf(),
                    location: format!("line {}", i + 1),
                    message: "is not UTF-8 text".into(),
                });
            }
            Err(source) => {
                return Err(Error::Io {
                    path: path.to_path_buf(),
                    source,
                });
            }
        }
    }
    table.finish()
}

/// Parses the text of a ground-truth CSV as [`read_ground_truth_csv`] does; `path_for_errors`
/// names the file in every error.
pub fn parse_ground_truth_csv(text: &str, path_for_errors: &Path) -> Result<BTreeMap<i64, Joints>> {
    let mut table = GroundTruthTable::new(path_for_errors);
    for (i, line) in text.lines().enumerate() {
        table.row(i + 1, line)?;
    }
    table.finish()
}

/// A ground-truth CSV being read row by row: per frame, its first line, the line of each
/// joint given so far (0 = not yet) and the joints.
pub(super) struct GroundTruthTable<'a> {
    path: &'a Path,
    header_seen: bool,
    frames: BTreeMap<i64, (usize, [usize; JOINT_COUNT], Joints)>,
}

impl<'a> GroundTruthTable<'a> {
    fn new(path: &'a Path) -> Self {
        Self {
            path,
            header_seen: false,
            frames: BTreeMap::new(),
        }
    }

    fn at(&self, line: usize, message: String) -> Error {
        Error::Invalid {
            path: self.path.to_path_buf(),
            location: format!("line {line}"),
            message,
        }
    }

    /// Reads line number `line` (from 1).
    fn row(&mut self, line: usize, text: &str) -> Result<()> {
        if !self.header_seen {
            let header = text.strip_prefix('\u{feff}').unwrap_or(text);
            if header.trim_end_matches('\r') != GROUND_TRUTH_HEADER {
                return Err(self.at(
                    1,
                    format!("header is `{header}`, expected `{GROUND_TRUTH_HEADER}`"),
                ));
            }
            self.header_seen = true;
            return Ok(());
        }
        let row = text.trim_end_matches('\r');
        if row.trim().is_empty() {
            return Ok(());
        }
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != 5 {
            return Err(self.at(
                line,
                format!(
                    "expected 5 comma-separated fields `{GROUND_TRUTH_HEADER}`, got {}",
                    fields.len()
                ),
            ));
        }
        let frame: i64 = fields[0].parse().map_err(|_| {
            self.at(
                line,
                format!(
                    "`frame` must be an integer frame number, got `{}`",
                    fields[0]
                ),
            )
        })?;
        let joint = Joint::from_name(fields[1]).ok_or_else(|| {
            let names: Vec<&str> = Joint::ALL.iter().map(|j| j.name()).collect();
            self.at(
                line,
                format!(
                    "unknown joint `{}`; expected one of {}",
                    fields[1],
                    names.join(", ")
                ),
            )
        })?;
        let mut xyz = [0.0; 3];
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            let text = fields[2 + k];
            let v: f64 = text.parse().map_err(|_| {
                self.at(
                    line,
                    format!("`{name}` must be a number in metres, got `{text}`"),
                )
            })?;
            if !v.is_finite() {
                return Err(self.at(line, format!("`{name}` must be finite, got `{text}`")));
            }
            xyz[k] = v;
        }
        let entry = self.frames.entry(frame).or_insert((
            line,
            [0; JOINT_COUNT],
            [Pt3::origin(); JOINT_COUNT],
        ));
        let first = entry.1[joint.index()];
        if first > 0 {
            return Err(self.at(
                line,
                format!(
                    "duplicate row for frame {frame}, joint `{}` (first given on line {first})",
                    joint.name()
                ),
            ));
        }
        entry.1[joint.index()] = line;
        entry.2[joint.index()] = Pt3::new(xyz[0], xyz[1], xyz[2]);
        Ok(())
    }

    /// The table, once every frame is checked to have all its joints.
    fn finish(self) -> Result<BTreeMap<i64, Joints>> {
        if !self.header_seen {
            return Err(self.at(
                1,
                format!("the file is empty; expected the header `{GROUND_TRUTH_HEADER}`"),
            ));
        }
        for (frame, (line, lines, _)) in &self.frames {
            let missing: Vec<&str> = Joint::ALL
                .iter()
                .filter(|j| lines[j.index()] == 0)
                .map(|j| j.name())
                .collect();
            if !missing.is_empty() {
                return Err(self.at(
                    *line,
                    format!(
                        "frame {frame} has {} of the {JOINT_COUNT} joints; missing: {} (leave a \
                         frame out entirely when its motion capture is invalid)",
                        JOINT_COUNT - missing.len(),
                        missing.join(", ")
                    ),
                ));
            }
        }
        Ok(self
            .frames
            .into_iter()
            .map(|(frame, (_, _, joints))| (frame, joints))
            .collect())
    }
}
