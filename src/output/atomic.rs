//! Output files that never destroy a result: every file geardyn writes is written under a
//! temporary name beside its target and renamed over it only once it is complete.
//!
//! Why: a run that fails, is stopped or crashes half-way must leave the previous result
//! (a log, a report, a plot) as it was. Writing in place truncates the old file first.
//!
//! How:
//! - The new file is `STEM.partial.EXT` in the target's folder (`runup.partial.mcap`,
//!   `report.partial.md`): the same file system, so the final rename is atomic, and the
//!   extension stays, so a reader that goes by extension (Foxglove, an image viewer)
//!   still opens what a crash (kill -9, power loss) left behind. A partial file from an
//!   earlier crash is replaced by the next attempt.
//! - [`Target::commit`] flushes the data to disk (fsync) before the rename and the folder
//!   after it, so that after a crash the target is either the old file or the whole new one.
//! - A result that is complete as a file but not as a result (a run stopped by Ctrl-C, or
//!   one that diverged) is kept beside the target under a name that says so,
//!   [`Target::keep_as`]: `runup.stopped.mcap`. The previous complete result stays.
//! - A target that exists and is not a regular file (`/dev/null`, a named pipe, a
//!   terminal) is written directly: it holds no result to protect, and renaming over it
//!   would replace the device.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Where a file is being written and where it goes when it is done.
#[derive(Debug, Clone)]
pub struct Target {
    /// The name the user asked for.
    path: PathBuf,
    /// Where the data is written meanwhile (the target itself for a special file).
    writing: PathBuf,
}

/// `dir/STEM.LABEL.EXT` for `dir/STEM.EXT` (`dir/STEM.LABEL` without an extension).
pub fn labelled(path: &Path, label: &str) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}.{label}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{label}"),
    };
    path.with_file_name(name)
}

/// The name a file is written under until it is complete: `STEM.partial.EXT`.
pub fn partial(path: &Path) -> PathBuf {
    labelled(path, "partial")
}

impl Target {
    /// Opens the temporary file for writing (truncating a stale one) in the target's
    /// folder, which must exist. Nothing happens to `path` itself.
    pub fn create(path: &Path) -> io::Result<(Self, File)> {
        Self::create_as(path, "partial")
    }

    /// Like [`Target::create`], with the temporary name `STEM.LABEL.EXT` (for a writer whose
    /// input may be `STEM.partial.EXT`: `geardyn recover`).
    pub fn create_as(path: &Path, label: &str) -> io::Result<(Self, File)> {
        if path.file_name().is_none() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "expected a file name, found a folder",
            ));
        }
        let existing = std::fs::metadata(path).ok();
        if existing.as_ref().is_some_and(|m| m.is_dir()) {
            return Err(io::Error::new(
                io::ErrorKind::IsADirectory,
                "expected a file name, found a folder",
            ));
        }
        let special = existing.is_some_and(|m| !m.is_file());
        let writing = if special {
            path.to_path_buf()
        } else {
            labelled(path, label)
        };
        let file = if special {
            std::fs::OpenOptions::new().write(true).open(&writing)?
        } else {
            // Readable too: what a writer wrote can be copied out of the open file if the
            // file is deleted under it (output/mcap_log.rs).
            std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(true)
                .open(&writing)?
        };
        let target = Self {
            path: path.to_path_buf(),
            writing,
        };
        Ok((target, file))
    }

    /// The final name.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The name the data is being written under.
    pub fn writing(&self) -> &Path {
        &self.writing
    }

    fn is_direct(&self) -> bool {
        self.writing == self.path
    }

    /// The data is complete: renames it over the target. `file` (if still open) is flushed
    /// to disk first. Returns the final path.
    pub fn commit(self, file: Option<&File>) -> io::Result<PathBuf> {
        let to = self.path.clone();
        self.move_to(file, &to)
    }

    /// The file is complete but the result is not (a stopped run): keeps it beside the
    /// target as `STEM.LABEL.EXT`, leaving the target as it was. Returns where it is.
    pub fn keep_as(self, file: Option<&File>, label: &str) -> io::Result<PathBuf> {
        let to = labelled(&self.path, label);
        self.move_to(file, &to)
    }

    fn move_to(self, file: Option<&File>, to: &Path) -> io::Result<PathBuf> {
        if self.is_direct() {
            return Ok(self.path);
        }
        match file {
            Some(f) => f.sync_all()?,
            None => File::open(&self.writing)?.sync_all()?,
        }
        std::fs::rename(&self.writing, to)?;
        // The rename itself reaches the disk with the folder's entry.
        if let Some(dir) = to.parent() {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(to.to_path_buf())
    }
}

/// Writes `bytes` to `path` through a temporary file: `path` is replaced only by the
/// complete new content.
pub fn write(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    let (target, mut file) = Target::create(path)?;
    file.write_all(bytes.as_ref())?;
    file.flush()?;
    target.commit(Some(&file))?;
    Ok(())
}

/// [`write`] for data produced piece by piece: `produce` writes into a buffered writer on
/// the temporary file (no copy of the whole file in memory), which becomes `path` once
/// `produce` has succeeded and the data is on disk. On an error the target stays as it was.
pub fn write_with(path: &Path, produce: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let (target, file) = Target::create(path)?;
    let mut out = io::BufWriter::with_capacity(1 << 20, file);
    produce(&mut out)?;
    let file = out.into_inner().map_err(|e| e.into_error())?;
    target.commit(Some(&file))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("geardyn-atomic-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn names_keep_the_extension() {
        assert_eq!(partial(Path::new("a/runup.mcap")), Path::new("a/runup.partial.mcap"));
        assert_eq!(
            labelled(Path::new("runup.mcap"), "stopped"),
            Path::new("runup.stopped.mcap")
        );
        assert_eq!(partial(Path::new("notes")), Path::new("notes.partial"));
    }

    #[test]
    fn the_old_file_stays_until_the_new_one_is_complete() {
        let d = dir("replace");
        let path = d.join("report.md");
        std::fs::write(&path, "old").unwrap();
        let (target, mut file) = Target::create(&path).unwrap();
        file.write_all(b"new, half").unwrap();
        // Not committed: the old file is untouched, the new one clearly named.
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(
            std::fs::read_to_string(d.join("report.partial.md")).unwrap(),
            "new, half"
        );
        file.write_all(b" and the rest").unwrap();
        target.commit(Some(&file)).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new, half and the rest");
        assert!(!d.join("report.partial.md").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn an_incomplete_result_is_kept_beside_the_old_one() {
        let d = dir("keep");
        let path = d.join("run.mcap");
        std::fs::write(&path, "complete").unwrap();
        let (target, mut file) = Target::create(&path).unwrap();
        file.write_all(b"stopped early").unwrap();
        let kept = target.keep_as(Some(&file), "stopped").unwrap();
        assert_eq!(kept, d.join("run.stopped.mcap"));
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "complete");
        assert_eq!(std::fs::read_to_string(&kept).unwrap(), "stopped early");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn special_files_are_written_directly_and_folders_are_not_made() {
        write(Path::new("/dev/null"), b"discarded").unwrap();
        assert!(std::fs::metadata("/dev/null").is_ok_and(|m| !m.is_file()));
        let d = dir("nested");
        assert!(write(&d.join("a/b/c.json"), "{}").is_err());
        assert!(!d.join("a").exists());
        // A folder is not a file name; nothing is written beside it.
        assert!(Target::create(&d).is_err());
        assert!(!partial(&d).exists());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
