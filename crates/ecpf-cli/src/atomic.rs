//! Outputs that appear whole or not at all: every file and folder ecpf writes goes to a
//! temporary name beside its destination and is renamed into place when complete, so a crash,
//! a full disk or Ctrl-C never leaves half a file under the name the user asked for.
//!
//! The rules, the same for every command:
//! - a destination that exists is refused unless `force` (an empty folder counts as absent);
//! - the temporary name is `.NAME.tmp-PID-K` for files and `NAME.tmp-PID` for folders, beside
//!   the destination, so the rename never crosses file systems;
//! - [`check_writable`] creates and removes a probe file in the destination's folder before
//!   the long work starts, so an unwritable path is reported at once.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Result, SequenceError};

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

fn io_error(path: &Path) -> impl FnOnce(io::Error) -> SequenceError + '_ {
    move |source| SequenceError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn already_exists(path: &Path, what: &str) -> SequenceError {
    SequenceError::Io {
        path: path.to_path_buf(),
        source: io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!("{what}; nothing was written (use --force to replace it)"),
        ),
    }
}

/// The folder a destination lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."))
}

/// `NAME.<what>-<pid>` beside `path`.
pub fn sibling(path: &Path, what: &str) -> Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| SequenceError::Io {
        path: path.to_path_buf(),
        source: io::Error::new(
            io::ErrorKind::InvalidInput,
            "the output needs a final name (not `.`, `..` or `/`)",
        ),
    })?;
    let mut name = name.to_os_string();
    name.push(format!(".{what}-{}", std::process::id()));
    Ok(path.with_file_name(name))
}

fn is_empty_dir(dir: &Path) -> Result<bool> {
    let mut entries = fs::read_dir(dir).map_err(io_error(dir))?;
    Ok(entries.next().is_none())
}

/// Refuses a folder destination that exists and is not an empty folder (unless `force` and a
/// folder).
pub fn check_target_dir(dir: &Path, force: bool) -> Result<()> {
    match fs::symlink_metadata(dir) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(SequenceError::Io {
            path: dir.to_path_buf(),
            source,
        }),
        Ok(meta) if !meta.is_dir() => Err(SequenceError::Io {
            path: dir.to_path_buf(),
            source: io::Error::new(
                io::ErrorKind::AlreadyExists,
                "exists and is not a folder; choose another output folder",
            ),
        }),
        Ok(_) if force || is_empty_dir(dir)? => Ok(()),
        Ok(_) => Err(already_exists(dir, "the folder exists and is not empty")),
    }
}

/// Refuses a file destination that exists (unless `force`) or is a folder.
pub fn check_target_file(path: &Path, force: bool) -> Result<()> {
    match fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(SequenceError::Io {
            path: path.to_path_buf(),
            source,
        }),
        Ok(meta) if meta.is_dir() => Err(SequenceError::Io {
            path: path.to_path_buf(),
            source: io::Error::new(
                io::ErrorKind::AlreadyExists,
                "is a folder; an output file was expected",
            ),
        }),
        Ok(_) if force => Ok(()),
        Ok(_) => Err(already_exists(path, "the file exists")),
    }
}

/// Checks before the long work that `path` can be written: its folder exists and accepts a
/// new file (a probe is created, written and removed).
pub fn check_writable(path: &Path) -> Result<()> {
    let dir = parent_dir(path);
    let probe = dir.join(format!(
        ".ecpf-probe-{}-{}",
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        let mut file = fs::File::create(&probe)?;
        file.write_all(&[0u8; 4096])?;
        file.sync_all()
    })();
    let _ = fs::remove_file(&probe);
    result.map_err(|source| SequenceError::Io {
        path: path.to_path_buf(),
        source: io::Error::new(
            source.kind(),
            format!("cannot write in {}: {source}", dir.display()),
        ),
    })
}

/// Moves the complete folder `tmp` to `dir`, replacing an old `dir` only when `force`.
pub fn install_dir(tmp: &Path, dir: &Path, force: bool) -> Result<()> {
    check_target_dir(dir, force)?;
    if fs::symlink_metadata(dir).is_err() {
        return fs::rename(tmp, dir).map_err(io_error(dir));
    }
    if is_empty_dir(dir)? {
        fs::remove_dir(dir).map_err(io_error(dir))?;
        return fs::rename(tmp, dir).map_err(io_error(dir));
    }
    let old = sibling(dir, "old")?;
    if fs::symlink_metadata(&old).is_ok() {
        fs::remove_dir_all(&old).map_err(io_error(&old))?;
    }
    fs::rename(dir, &old).map_err(io_error(dir))?;
    if let Err(source) = fs::rename(tmp, dir) {
        let _ = fs::rename(&old, dir);
        return Err(SequenceError::Io {
            path: dir.to_path_buf(),
            source,
        });
    }
    // The new folder is in place; failing to delete the old copy loses nothing.
    let _ = fs::remove_dir_all(&old);
    Ok(())
}

/// A fresh temporary folder beside `dir` for its new contents (an old one of this process is
/// removed first).
pub fn temp_dir_for(dir: &Path) -> Result<PathBuf> {
    let tmp = sibling(dir, "tmp")?;
    if fs::symlink_metadata(&tmp).is_ok() {
        fs::remove_dir_all(&tmp).map_err(io_error(&tmp))?;
    }
    fs::create_dir_all(&tmp).map_err(io_error(&tmp))?;
    Ok(tmp)
}

/// A file being written under a temporary name; [`AtomicFile::commit`] renames it onto its
/// destination, and dropping it uncommitted removes the temporary file.
#[derive(Debug)]
pub struct AtomicFile {
    temp: PathBuf,
    dest: PathBuf,
    writer: Option<BufWriter<fs::File>>,
}

impl AtomicFile {
    /// Starts writing `dest` (refused when it exists, unless `force`).
    pub fn create(dest: &Path, force: bool) -> Result<Self> {
        check_target_file(dest, force)?;
        let name = dest
            .file_name()
            .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
        let temp = parent_dir(dest).join(format!(
            ".{name}.tmp-{}-{}",
            std::process::id(),
            TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let file = fs::File::create(&temp).map_err(io_error(dest))?;
        Ok(Self {
            temp,
            dest: dest.to_path_buf(),
            writer: Some(BufWriter::new(file)),
        })
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// The writer of the temporary file.
    pub fn writer(&mut self) -> Result<&mut BufWriter<fs::File>> {
        self.writer.as_mut().ok_or_else(|| SequenceError::Io {
            path: self.dest.clone(),
            source: io::Error::other("the file was already committed"),
        })
    }

    /// Writes `bytes`.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let dest = self.dest.clone();
        self.writer()?.write_all(bytes).map_err(io_error(&dest))
    }

    /// Flushes, syncs and renames the file onto its destination.
    pub fn commit(mut self) -> Result<()> {
        let Some(writer) = self.writer.take() else {
            return Ok(());
        };
        let result = (|| {
            let file = writer.into_inner().map_err(|e| e.into_error())?;
            file.sync_all()?;
            drop(file);
            fs::rename(&self.temp, &self.dest)
        })();
        if result.is_err() {
            let _ = fs::remove_file(&self.temp);
        }
        result.map_err(io_error(&self.dest))
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = fs::remove_file(&self.temp);
        }
    }
}

/// Writes `bytes` to `path` through a temporary file (replacing an existing file).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut file = AtomicFile::create(path, true)?;
    file.write_all(bytes)?;
    file.commit()
}
