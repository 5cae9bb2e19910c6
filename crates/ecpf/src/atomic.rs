//! Outputs that appear whole or not at all, and never at the cost of a file ecpf did not write.
//!
//! Every file and folder ecpf writes is first written inside a *staging folder*: a fresh folder
//! `.NAME.ecpf-tmp-PID-K` created exclusively beside the destination, so the
//! final rename never crosses file systems and no planted file or symbolic link can be written
//! through. When the output is complete it is renamed into place; a crash, a full disk or
//! Ctrl-C never leaves half a file under the name the user asked for, and every staging folder
//! still open is listed so that [`remove_staged`] can delete them all (the second Ctrl-C).
//!
//! The rules, the same for every command:
//! - a file destination that exists is replaced only with `force`, and never when it is a
//!   folder;
//! - a folder destination that exists is replaced only with `force` **and** only when ecpf made
//!   it (it holds the [`OUTPUT_MARKER`] file) or it is empty; any other folder is refused with
//!   an error naming the folder and a file that is in the way;
//! - [`check_apart`] refuses an output that is, contains or lies inside an input;
//! - [`check_writable`] creates (exclusively), writes and removes a probe file in the
//!   destination's folder before the long work starts, so an unwritable path is reported at
//!   once; it never opens a file it did not create.

use std::collections::BTreeSet;
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// The file that marks a folder as written by ecpf: `--force` replaces only such folders (or
/// empty ones).
pub const OUTPUT_MARKER: &str = ".ecpf-output";

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Staging folders not yet committed or removed.
static STAGED: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

/// How many names [`Staging::beside`] tries before giving up (each is taken only when free).
const NAME_TRIES: u32 = 1000;

fn io_error(path: &Path) -> impl FnOnce(io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn refused(path: &Path, kind: io::ErrorKind, message: String) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source: io::Error::new(kind, message),
    }
}

fn staged() -> std::sync::MutexGuard<'static, BTreeSet<PathBuf>> {
    STAGED
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Holds the list of staging folders locked: while it lives, no new staging folder can be
/// made in this process.
pub struct StagingClosed(#[allow(dead_code)] std::sync::MutexGuard<'static, BTreeSet<PathBuf>>);

/// Removes every staging folder still open in this process and keeps the list locked, so that
/// none is made until the guard is dropped: for the second Ctrl-C, which then exits at once.
/// The outputs not yet complete are dropped; nothing half-written is left.
pub fn remove_staged() -> StagingClosed {
    let mut list = staged();
    for dir in list.iter() {
        let _ = fs::remove_dir_all(dir);
    }
    list.clear();
    StagingClosed(list)
}

/// The folder a destination lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    path.parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."))
}

/// The destination's final name; `.`, `..` and `/` have none.
fn final_name(path: &Path) -> Result<&std::ffi::OsStr> {
    match path.components().next_back() {
        Some(Component::Normal(name)) => Ok(name),
        _ => Err(refused(
            path,
            io::ErrorKind::InvalidInput,
            "the output needs a final name of its own (not `.`, `..` or `/`)".to_string(),
        )),
    }
}

/// Creates `dir` exclusively: it must not exist (not even as a symbolic link). It gets the
/// permissions of any new folder (the umask's), since a folder output is renamed into place
/// as it is.
fn create_dir_new(dir: &Path) -> io::Result<()> {
    fs::DirBuilder::new().create(dir)
}

/// Opens `path` for writing only if this call creates it (a planted file or link is refused).
fn create_file_new(path: &Path) -> io::Result<fs::File> {
    fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
}

/// A fresh, empty folder `.<name>.ecpf-<what>-PID-K` beside `dest`, created exclusively; with
/// `list`, it is listed for [`remove_staged`] before anyone else can look.
fn fresh_sibling(
    dest: &Path,
    what: &str,
    mut list: Option<&mut BTreeSet<PathBuf>>,
) -> Result<PathBuf> {
    let name = final_name(dest)?.to_string_lossy().into_owned();
    let parent = parent_dir(dest);
    for _ in 0..NAME_TRIES {
        let k = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = parent.join(format!(".{name}.ecpf-{what}-{}-{k}", std::process::id()));
        match create_dir_new(&dir) {
            Ok(()) => {
                if let Some(list) = list.as_deref_mut() {
                    list.insert(dir.clone());
                }
                return Ok(dir);
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(source) => {
                return Err(refused(
                    dest,
                    source.kind(),
                    format!("cannot write in {}: {source}", parent.display()),
                ));
            }
        }
    }
    Err(refused(
        dest,
        io::ErrorKind::AlreadyExists,
        format!(
            "no free temporary name beside it after {NAME_TRIES} tries; remove the `.{name}.ecpf-*` entries in {}",
            parent.display()
        ),
    ))
}

/// A private staging folder beside a destination (see the [module docs](self)). Dropped
/// without a commit, it is removed with everything in it.
#[derive(Debug)]
pub struct Staging {
    dir: PathBuf,
    dest: PathBuf,
    open: bool,
}

impl Staging {
    /// A fresh staging folder beside `dest`, created exclusively and listed for
    /// [`remove_staged`].
    pub fn beside(dest: &Path) -> Result<Self> {
        // The list stays locked from the folder's creation to its listing.
        let dir = fresh_sibling(dest, "tmp", Some(&mut staged()))?;
        Ok(Self {
            dir,
            dest: dest.to_path_buf(),
            open: true,
        })
    }

    /// The staging folder: the new folder itself for a folder output.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Where a file output is written inside the staging folder (its final name).
    pub fn file_path(&self) -> PathBuf {
        self.dir
            .join(self.dest.file_name().unwrap_or_else(|| "output".as_ref()))
    }

    fn close(&mut self) {
        self.open = false;
        staged().remove(&self.dir);
    }

    /// Moves the staged file ([`Staging::file_path`]) onto the destination, replacing a file
    /// there (the caller checked `force` before the work), and removes the staging folder.
    pub fn commit_file(mut self) -> Result<()> {
        let file = self.file_path();
        if let Ok(meta) = fs::symlink_metadata(&self.dest)
            && meta.is_dir()
        {
            return Err(refused(
                &self.dest,
                io::ErrorKind::AlreadyExists,
                "is a folder; an output file was expected".to_string(),
            ));
        }
        fs::rename(&file, &self.dest).map_err(io_error(&self.dest))?;
        let _ = fs::remove_dir_all(&self.dir);
        self.close();
        Ok(())
    }

    /// Writes the [`OUTPUT_MARKER`] of a folder output made by `command` into the staging
    /// folder.
    pub fn mark(&self, command: &str) -> Result<()> {
        let path = self.dir.join(OUTPUT_MARKER);
        let mut file = create_file_new(&path).map_err(io_error(&path))?;
        let text = format!(
            "This folder was written by ecpf {} (`ecpf {command}`); `--force` may replace it.\n",
            env!("CARGO_PKG_VERSION")
        );
        file.write_all(text.as_bytes()).map_err(io_error(&path))
    }

    /// Moves the staging folder onto the destination folder. A destination that exists is
    /// replaced only when `force` and it is empty or marked ([`check_target_dir`], checked
    /// again here); the old folder is removed once the new one is in place.
    pub fn commit_dir(mut self, force: bool) -> Result<()> {
        check_target_dir(&self.dest, force)?;
        let dest = self.dest.clone();
        if fs::symlink_metadata(&dest).is_err() {
            fs::rename(&self.dir, &dest).map_err(io_error(&dest))?;
            self.close();
            return Ok(());
        }
        // The old folder is renamed onto a fresh empty folder of ours (rename replaces an
        // empty directory), then the new one into place.
        let old = fresh_sibling(&dest, "old", None)?;
        if let Err(source) = fs::rename(&dest, &old) {
            let _ = fs::remove_dir(&old);
            return Err(io_error(&dest)(source));
        }
        if let Err(source) = fs::rename(&self.dir, &dest) {
            let _ = fs::rename(&old, &dest);
            return Err(io_error(&dest)(source));
        }
        self.close();
        // The new folder is in place; failing to delete the old copy loses nothing.
        let _ = fs::remove_dir_all(&old);
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if self.open {
            let _ = fs::remove_dir_all(&self.dir);
            self.close();
        }
    }
}

/// The first entry of a folder, by name; `None` when it is empty.
fn first_entry(dir: &Path) -> Result<Option<String>> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .map_err(io_error(dir))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    Ok(names
        .iter()
        .find(|n| *n != OUTPUT_MARKER)
        .or(names.first())
        .cloned())
}

/// Whether `dir` carries ecpf's [`OUTPUT_MARKER`] (a regular file, not a link).
fn is_marked(dir: &Path) -> bool {
    fs::symlink_metadata(dir.join(OUTPUT_MARKER)).is_ok_and(|m| m.is_file())
}

/// Refuses a folder destination that exists, unless it is empty, or `force` is given and
/// ecpf made it ([`OUTPUT_MARKER`]). The error names the folder and a file in the way.
pub fn check_target_dir(dir: &Path, force: bool) -> Result<()> {
    final_name(dir)?;
    match fs::symlink_metadata(dir) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(io_error(dir)(source)),
        Ok(meta) if !meta.is_dir() => Err(refused(
            dir,
            io::ErrorKind::AlreadyExists,
            "exists and is not a folder; choose another output folder".to_string(),
        )),
        Ok(_) => {
            let Some(entry) = first_entry(dir)? else {
                return Ok(());
            };
            if !is_marked(dir) {
                return Err(refused(
                    dir,
                    io::ErrorKind::AlreadyExists,
                    format!(
                        "the folder holds `{entry}`, which ecpf did not write; ecpf replaces only \
                         an empty folder or one it made (with {OUTPUT_MARKER} in it), even with \
                         --force; nothing was written (choose another output folder)"
                    ),
                ));
            }
            if force {
                Ok(())
            } else {
                Err(refused(
                    dir,
                    io::ErrorKind::AlreadyExists,
                    "the folder holds an earlier ecpf output; nothing was written (use --force \
                     to replace it)"
                        .to_string(),
                ))
            }
        }
    }
}

/// Refuses a file destination that exists (unless `force`) or is a folder.
pub fn check_target_file(path: &Path, force: bool) -> Result<()> {
    final_name(path)?;
    match fs::symlink_metadata(path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(io_error(path)(source)),
        Ok(meta) if meta.is_dir() => Err(refused(
            path,
            io::ErrorKind::AlreadyExists,
            "is a folder; an output file was expected".to_string(),
        )),
        Ok(_) if force => Ok(()),
        Ok(_) => Err(refused(
            path,
            io::ErrorKind::AlreadyExists,
            "the file exists; nothing was written (use --force to replace it)".to_string(),
        )),
    }
}

/// Checks before the long work that `path` can be written: its folder exists and accepts a
/// new file. A probe file is created exclusively (a name already taken, by a file or a link,
/// is skipped, never opened), written and removed.
pub fn check_writable(path: &Path) -> Result<()> {
    let dir = parent_dir(path);
    let cannot = |source: io::Error| {
        refused(
            path,
            source.kind(),
            format!("cannot write in {}: {source}", dir.display()),
        )
    };
    for _ in 0..NAME_TRIES {
        let probe = dir.join(format!(
            ".ecpf-probe-{}-{}",
            std::process::id(),
            TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let mut file = match create_file_new(&probe) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(cannot(e)),
        };
        let result = file.write_all(&[0u8; 4096]).and_then(|()| file.sync_all());
        drop(file);
        let _ = fs::remove_file(&probe);
        return result.map_err(cannot);
    }
    Err(cannot(io::Error::new(
        io::ErrorKind::AlreadyExists,
        "no free probe name",
    )))
}

/// `path` made absolute with symbolic links resolved as far as it exists, and `.` and `..`
/// resolved in the part that does not exist yet.
pub fn resolved(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .unwrap_or_else(|_| PathBuf::from("/"))
            .join(path)
    };
    let mut existing = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = fs::canonicalize(existing) {
            let mut out = real;
            for c in rest.iter().rev() {
                match c {
                    Component::ParentDir => {
                        out.pop();
                    }
                    Component::CurDir => {}
                    other => out.push(other.as_os_str()),
                }
            }
            return out;
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(parent), Some(last)) => {
                rest.push(last);
                existing = parent;
            }
            _ => return absolute,
        }
    }
}

/// Refuses an output that is, contains or lies inside one of `inputs`, comparing resolved
/// paths ([`resolved`]) so that `.`, `..` and symbolic links cannot hide it. Each path comes
/// with the name the user knows it by (`--out`, `--input`).
pub fn check_apart(output: (&str, &Path), inputs: &[(&str, &Path)]) -> Result<()> {
    let (out_name, out_path) = output;
    let out = resolved(out_path);
    for &(in_name, in_path) in inputs {
        let input = resolved(in_path);
        let relation = if out == input {
            "is"
        } else if input.starts_with(&out) {
            "contains"
        } else if out.starts_with(&input) {
            "lies inside"
        } else {
            continue;
        };
        return Err(refused(
            out_path,
            io::ErrorKind::InvalidInput,
            format!(
                "the output ({out_name}) {relation} the input {} ({in_name}); nothing was \
                 written (choose an output apart from every input)",
                in_path.display()
            ),
        ));
    }
    Ok(())
}

/// A fresh staging folder for the new contents of the folder `dir`, which is checked first
/// ([`check_target_dir`]) and marked as ecpf's output of `command`.
pub fn stage_dir(dir: &Path, force: bool, command: &str) -> Result<Staging> {
    check_target_dir(dir, force)?;
    let staging = Staging::beside(dir)?;
    staging.mark(command)?;
    Ok(staging)
}

/// A file being written in a [`Staging`] folder; [`AtomicFile::commit`] renames it onto its
/// destination, and dropping it uncommitted removes it.
#[derive(Debug)]
pub struct AtomicFile {
    // The writer is dropped (flushed) before its staging folder is removed.
    writer: Option<BufWriter<fs::File>>,
    staging: Staging,
}

impl AtomicFile {
    /// Starts writing `dest` (refused when it exists, unless `force`).
    pub fn create(dest: &Path, force: bool) -> Result<Self> {
        check_target_file(dest, force)?;
        let staging = Staging::beside(dest)?;
        let file = create_file_new(&staging.file_path()).map_err(io_error(dest))?;
        Ok(Self {
            writer: Some(BufWriter::new(file)),
            staging,
        })
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        self.staging.dest()
    }

    /// The writer of the staged file.
    pub fn writer(&mut self) -> Result<&mut BufWriter<fs::File>> {
        let dest = self.staging.dest().to_path_buf();
        self.writer.as_mut().ok_or_else(|| Error::Io {
            path: dest,
            source: io::Error::other("the file was already committed"),
        })
    }

    /// Writes `bytes`.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<()> {
        let dest = self.staging.dest().to_path_buf();
        self.writer()?.write_all(bytes).map_err(io_error(&dest))
    }

    /// Flushes, syncs and renames the file onto its destination.
    pub fn commit(mut self) -> Result<()> {
        let Some(writer) = self.writer.take() else {
            return Ok(());
        };
        let dest = self.staging.dest().to_path_buf();
        let file = writer
            .into_inner()
            .map_err(|e| io_error(&dest)(e.into_error()))?;
        file.sync_all().map_err(io_error(&dest))?;
        drop(file);
        self.staging.commit_file()
    }
}

/// Writes `bytes` to `path` through a staged file (replacing an existing file).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut file = AtomicFile::create(path, true)?;
    file.write_all(bytes)?;
    file.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tests take turns: one of them removes every staging folder of the process.
    static TURNS: Mutex<()> = Mutex::new(());

    /// A fresh folder for one test, and its turn.
    fn scratch(tag: &str) -> (PathBuf, std::sync::MutexGuard<'static, ()>) {
        let turn = TURNS
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let dir = std::env::temp_dir().join(format!("ecpf-atomic-{}-{tag}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        (dir, turn)
    }

    #[cfg(unix)]
    #[test]
    fn links_planted_at_the_next_temporary_names_are_never_followed() {
        let (dir, _turn) = scratch("planted");
        let victim = dir.join("victim.txt");
        fs::write(&victim, "precious").unwrap();
        let victim_dir = dir.join("victim-dir");
        fs::create_dir_all(&victim_dir).unwrap();
        fs::write(victim_dir.join("keep.txt"), "keep").unwrap();
        let pid = std::process::id();
        let next = TEMP_COUNTER.load(Ordering::Relaxed);
        for k in next..next + 200 {
            let link = |name: String, target: &Path| {
                std::os::unix::fs::symlink(target, dir.join(name)).unwrap();
            };
            link(format!(".ecpf-probe-{pid}-{k}"), &victim);
            link(format!(".out.bin.ecpf-tmp-{pid}-{k}"), &victim_dir);
            link(format!(".results.ecpf-tmp-{pid}-{k}"), &victim_dir);
        }
        check_writable(&dir.join("out.bin")).unwrap();
        write_file(&dir.join("out.bin"), b"new").unwrap();
        let staging = stage_dir(&dir.join("results"), false, "test").unwrap();
        fs::write(staging.path().join("a.txt"), "a").unwrap();
        staging.commit_dir(false).unwrap();
        assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
        assert_eq!(
            fs::read_to_string(victim_dir.join("keep.txt")).unwrap(),
            "keep"
        );
        assert_eq!(fs::read_dir(&victim_dir).unwrap().count(), 1);
        assert_eq!(fs::read(dir.join("out.bin")).unwrap(), b"new");
        assert_eq!(fs::read_to_string(dir.join("results/a.txt")).unwrap(), "a");
        let _ = fs::remove_dir_all(&dir);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_at_the_destination_is_replaced_not_written_through() {
        let (dir, _turn) = scratch("dest-link");
        let victim = dir.join("victim.txt");
        fs::write(&victim, "precious").unwrap();
        let dest = dir.join("out.bin");
        std::os::unix::fs::symlink(&victim, &dest).unwrap();
        write_file(&dest, b"new").unwrap();
        assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
        assert!(!fs::symlink_metadata(&dest).unwrap().is_symlink());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn staging_folders_go_when_dropped_or_removed() {
        let (dir, _turn) = scratch("staged");
        let dropped = Staging::beside(&dir.join("a")).unwrap();
        let path = dropped.path().to_path_buf();
        assert!(path.is_dir());
        drop(dropped);
        assert!(!path.exists());
        let kept = Staging::beside(&dir.join("b")).unwrap();
        fs::write(kept.file_path(), "half").unwrap();
        drop(remove_staged());
        assert!(!kept.path().exists());
        assert_eq!(fs::read_dir(&dir).unwrap().count(), 0);
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn outputs_apart_from_inputs() {
        let (dir, _turn) = scratch("apart");
        let take = dir.join("take");
        fs::create_dir_all(take.join("cam1")).unwrap();
        let refused = |out: &Path| check_apart(("--out", out), &[("--input", &take)]).is_err();
        assert!(refused(&take));
        assert!(refused(&take.join("cam1/../results")));
        assert!(refused(&dir));
        assert!(refused(&take.join("new/deeper")));
        assert!(refused(&dir.join("other/../take")));
        assert!(!refused(&dir.join("take2")));
        assert!(!refused(&dir.join("results")));
        let _ = fs::remove_dir_all(&dir);
    }
}
