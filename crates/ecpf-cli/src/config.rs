//! The tuning file of `ecpf run --config FILE`: every parameter of the tracker, of the exemplar
//! matching and of the silhouettes, in TOML. `ecpf config` prints the defaults, which is also the reference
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
    /// What the file leaves out keeps its default, key by key at any depth (every type's
    /// `Default` is the tracker's, so a table that names one key keeps the defaults of the
    /// others).
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let config: ConfigFile = toml::from_str(text).map_err(|e| {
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

    /// Checks every value; `path` names errors, and the location is the key as the file
    /// spells it (`tracker.likelihood.scale` is `scale`, `matching.shortlist`,
    /// `silhouettes.self_learning_frames`).
    pub fn validate(&self, path: &Path) -> Result<()> {
        let invalid = |table: &str, e: VisionError| {
            let key = match &e {
                VisionError::InvalidParameter { name, .. } => (*name).to_string(),
                VisionError::Core(ecpf_core::CoreError::InvalidSetting { name, .. }) => {
                    (*name).to_string()
                }
                _ => "value".to_string(),
            };
            Error::Invalid {
                path: path.to_path_buf(),
                location: if table.is_empty() {
                    key
                } else {
                    format!("{table}.{key}")
                },
                message: e.to_string(),
            }
        };
        self.tracker.validate().map_err(|e| invalid("", e))?;
        self.matching
            .validate()
            .map_err(|e| invalid("matching", e))?;
        self.silhouettes
            .validate()
            .map_err(|e| invalid("silhouettes", e))?;
        Ok(())
    }
}
