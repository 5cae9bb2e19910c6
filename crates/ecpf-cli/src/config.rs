//! The tuning file of `ecpf run --config FILE`: every parameter of the tracker and of the
//! exemplar matching, in TOML. `ecpf config` prints the defaults, which is also the reference
//! of every key.
//!
//! Every table and key is optional: what a file leaves out keeps its default. An unknown key
//! or a value out of range is an error that names the file, the key and, for syntax errors,
//! the line. Per-DOF tables (`[tracker.sigma_smooth]`, ...) list all 25 degrees of freedom by
//! the names of [`ecpf_core::DOF_NAMES`] (m and rad per frame).

use std::path::Path;

use ecpf_vision::{MatchParams, SilhouetteParams, TrackerConfig, VisionError};
use serde::{Deserialize, Serialize};

use ecpf::{Error, Result};

/// The whole tuning file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConfigFile {
    /// The tracker: filter, particles, noise, likelihood, features.
    pub tracker: TrackerConfig,
    /// The exemplar matching: shortlist, outlier cost, transfer.
    pub matching: MatchParams,
    /// The silhouettes of takes without masks: the background model and the clean-up.
    pub silhouettes: SilhouetteParams,
}

/// Copies every key of `file` into `base`, descending into tables that both have.
fn merge_into(base: &mut toml::Table, file: toml::Table) {
    for (key, value) in file {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(f)) => merge_into(b, f),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// The header `ecpf config` prints above the defaults.
const HEADER: &str = "\
# ecpf tuning parameters, with their defaults (`ecpf config`).
# Pass a file like this one to `ecpf run --config FILE`; leave out what you keep as is.
# Units: m, rad, px, per frame; per-DOF tables list all 25 state values (see the state
# layout in ecpf_core::body). Flags on the command line override the file.
";

impl ConfigFile {
    /// The defaults as TOML, with a header comment.
    pub fn default_toml() -> String {
        let body = toml::to_string(&ConfigFile::default()).unwrap_or_default();
        format!("{HEADER}\n{body}")
    }

    /// Parses `text` (the contents of `path`, which only names errors) and checks every value.
    /// What the file names replaces the default key by key, at any depth: a table that names
    /// one key keeps the tracker's defaults for the others (whose own types' defaults differ,
    /// e.g. the likelihood's `scale`).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        // Read as the file's own type first: unknown keys, wrong types and syntax errors are
        // reported with their line.
        let _: ConfigFile = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => {
                    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                    format!("line {line}")
                }
                None => "TOML".to_string(),
            };
            Error::Invalid {
                path: path.to_path_buf(),
                location,
                message: e.message().trim().to_string(),
            }
        })?;
        let merged = (|| {
            let file: toml::Table = toml::from_str(text).map_err(|e| e.message().to_string())?;
            let mut merged =
                toml::Table::try_from(ConfigFile::default()).map_err(|e| e.to_string())?;
            merge_into(&mut merged, file);
            toml::Value::Table(merged)
                .try_into::<ConfigFile>()
                .map_err(|e| e.message().to_string())
        })();
        let config = merged.map_err(|message| Error::Invalid {
            path: path.to_path_buf(),
            location: "TOML".to_string(),
            message: message.trim().to_string(),
        })?;
        config.validate(path)?;
        Ok(config)
    }

    /// Reads and checks the file `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Checks every value; `path` names errors.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let invalid = |e: VisionError| {
            let location = match &e {
                VisionError::InvalidParameter { name, .. } => (*name).to_string(),
                VisionError::Core(ecpf_core::CoreError::InvalidSetting { name, .. }) => {
                    (*name).to_string()
                }
                _ => "value".to_string(),
            };
            Error::Invalid {
                path: path.to_path_buf(),
                location,
                message: e.to_string(),
            }
        };
        self.tracker.validate().map_err(invalid)?;
        self.silhouettes.validate().map_err(|e| match invalid(e) {
            Error::Invalid {
                path,
                location,
                message,
            } => Error::Invalid {
                path,
                location: format!("silhouettes.{location}"),
                message,
            },
            other => other,
        })?;
        let m = &self.matching;
        let bad = |name: &str, value: String, expected: &str| Error::Invalid {
            path: path.to_path_buf(),
            location: format!("matching.{name}"),
            message: format!("{value}: expected {expected}"),
        };
        if m.shortlist == 0 {
            return Err(bad("shortlist", "0".into(), "at least 1 exemplar"));
        }
        if m.representatives == 0 {
            return Err(bad("representatives", "0".into(), "at least 1 point"));
        }
        if !(m.outlier_cost.is_finite() && m.outlier_cost > 0.0) {
            return Err(bad(
                "outlier_cost",
                m.outlier_cost.to_string(),
                "a finite cost > 0",
            ));
        }
        if !(m.tps_lambda.is_finite() && m.tps_lambda >= 0.0) {
            return Err(bad(
                "tps_lambda",
                m.tps_lambda.to_string(),
                "a finite regulariser >= 0",
            ));
        }
        Ok(())
    }
}
