//! Output files: everything is written to a temporary name next to its destination and
//! renamed when complete, so no reader ever sees a half-written file under the final
//! name. [`AtomicFile`] is that temporary file; [`write_atomic`] writes bytes through it.

use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// An output file that could not be written; names the path.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("cannot create directory {dir}: {source}")]
    Directory {
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Temporary sibling name used while writing `path`.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// A file being written under its [`temp_path`] and moved to its destination by
/// [`commit`](AtomicFile::commit). Dropped without a commit (an error, a panic), it
/// removes the temporary file; a file already under the destination name is never
/// touched before the commit.
///
/// Write through [`create`](AtomicFile::create), or let a library that wants a path
/// write to [`temp_path`](AtomicFile::temp_path).
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl AtomicFile {
    /// Prepares writing `path`: creates its parent directory (the only error) and
    /// chooses the temporary name. Creates no file.
    pub fn new(path: &Path) -> std::io::Result<Self> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir)?;
        }
        Ok(AtomicFile {
            path: path.to_path_buf(),
            tmp: temp_path(path),
            committed: false,
        })
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The temporary file, to write to before the commit.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Creates (truncates) the temporary file for writing.
    pub fn create(&self) -> std::io::Result<std::fs::File> {
        std::fs::File::create(&self.tmp)
    }

    /// Renames the temporary file to the destination. Syncing the data first is the
    /// writer's job. On error the temporary file is removed (on drop).
    pub fn commit(mut self) -> std::io::Result<()> {
        std::fs::rename(&self.tmp, &self.path)?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path` atomically (temporary file + rename). Creates the parent
/// directory. The error names the path.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let file = AtomicFile::new(path).map_err(|source| OutputError::Directory {
        dir: path.parent().unwrap_or(Path::new("")).to_path_buf(),
        source,
    })?;
    (|| -> std::io::Result<()> {
        let mut f = file.create()?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        file.commit()
    })()
    .map_err(|source| OutputError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// The output set of one run: every file is written into a hidden temporary directory
/// inside the output directory, and [`commit`](OutputSet::commit) first removes the
/// stale files a previous run may have left (the names it is given), then moves the
/// new files in. So the directory never mixes files of two runs, a file under a final
/// name is always complete, and an interrupted or failed run leaves the previous
/// run's files removed only if it got as far as the commit. Dropped without a commit,
/// the temporary directory is removed.
#[derive(Debug)]
pub struct OutputSet {
    dir: PathBuf,
    tmp: PathBuf,
    names: Vec<String>,
    committed: bool,
}

impl OutputSet {
    /// Prepare writing into `dir` (created if needed).
    pub fn new(dir: &Path) -> Result<Self, OutputError> {
        let tmp = dir.join(format!(".partial-{}", std::process::id()));
        std::fs::create_dir_all(&tmp).map_err(|source| OutputError::Directory {
            dir: tmp.clone(),
            source,
        })?;
        Ok(OutputSet {
            dir: dir.to_path_buf(),
            tmp,
            names: Vec::new(),
            committed: false,
        })
    }

    /// Where a writer that wants a path writes `name`; register it with [`add`](Self::add).
    pub fn path(&self, name: &str) -> PathBuf {
        self.tmp.join(name)
    }

    /// A file written at [`path`](Self::path) becomes part of the set.
    pub fn add(&mut self, name: &str) {
        self.names.push(name.to_string());
    }

    /// Write `name` into the set.
    pub fn write(&mut self, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
        write_atomic(&self.path(name), bytes)?;
        self.add(name);
        Ok(())
    }

    /// Remove the `stale` names from the output directory, then move the set in.
    pub fn commit(mut self, stale: &[String]) -> Result<(), OutputError> {
        for name in stale {
            let p = self.dir.join(name);
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(source) => return Err(OutputError::Write { path: p, source }),
            }
        }
        for name in &self.names {
            let to = self.dir.join(name);
            std::fs::rename(self.tmp.join(name), &to)
                .map_err(|source| OutputError::Write { path: to, source })?;
        }
        self.committed = true;
        let _ = std::fs::remove_dir_all(&self.tmp);
        Ok(())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}
