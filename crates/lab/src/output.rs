//! Output files checked before a run starts and written whole at its end.
//!
//! A run's results must never be lost to an output path that could have been refused at the
//! start: [`OutputFile::new`] checks the path (not a directory, a known format, its
//! directory created and writable) before any compute is spent, and [`OutputFile::write`]
//! writes the whole file beside it and renames it into place, so that a reader (or a crash)
//! never sees half a file. Every error names the path and the operating system's error.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The format of an output file, from its extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.json`.
    Json,
    /// `.csv`.
    Csv,
}

/// A checked output path; see the [module documentation](self).
#[derive(Debug, Clone)]
pub struct OutputFile {
    what: &'static str,
    path: PathBuf,
    format: Format,
}

impl OutputFile {
    /// Checks `path` for the output `what` (`"--out"`, say): a `.json` or `.csv` file name,
    /// not a directory, in a directory that exists (created if missing) and takes new files.
    pub fn new(what: &'static str, path: &Path) -> Result<Self> {
        let refuse = |reason: String| Error::Output {
            what,
            path: path.to_path_buf(),
            reason,
        };
        if path.is_dir() {
            return Err(refuse(
                "is a directory; expected a file path ending in .json or .csv".into(),
            ));
        }
        let format = match path.extension().and_then(|e| e.to_str()) {
            Some("json") => Format::Json,
            Some("csv") => Format::Csv,
            other => {
                return Err(refuse(format!(
                    "unknown format {}; expected a file path ending in .json or .csv",
                    other.map_or("(no extension)".to_string(), |e| format!(".{e}"))
                )));
            }
        };
        let dir = parent(path);
        std::fs::create_dir_all(dir).map_err(|e| {
            refuse(format!(
                "cannot create its directory {}: {e}",
                dir.display()
            ))
        })?;
        // Writable now, or refused now: create (and remove) the file the result goes through.
        let probe = temporary(path);
        std::fs::File::create_new(&probe)
            .map_err(|e| refuse(format!("cannot write in {}: {e}", dir.display())))?;
        let _ = std::fs::remove_file(&probe);
        Ok(OutputFile {
            what,
            path: path.to_path_buf(),
            format,
        })
    }

    /// The path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The format its extension names.
    pub fn format(&self) -> Format {
        self.format
    }

    /// Writes `text` as the whole file: beside it first, then renamed into place.
    pub fn write(&self, text: &str) -> Result<()> {
        let fail = |reason: String| Error::Output {
            what: self.what,
            path: self.path.clone(),
            reason,
        };
        let temp = temporary(&self.path);
        let written = std::fs::File::create(&temp)
            .and_then(|mut f| f.write_all(text.as_bytes()).and_then(|()| f.sync_all()));
        if let Err(e) = written {
            let _ = std::fs::remove_file(&temp);
            return Err(fail(format!("cannot write {}: {e}", temp.display())));
        }
        std::fs::rename(&temp, &self.path).map_err(|e| {
            let _ = std::fs::remove_file(&temp);
            fail(format!("cannot rename {} to it: {e}", temp.display()))
        })
    }
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// `.NAME.PID.tmp` beside `path`: one per process, so that runs writing the same output at
/// once do not write into each other's half-finished file.
fn temporary(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    parent(path).join(format!(".{name}.{}.tmp", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rfx-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn paths_are_refused_before_anything_runs() {
        let d = dir("refused");
        let _ = std::fs::create_dir_all(d.join("sub.json"));
        for (path, says) in [
            (d.join("sub.json"), "is a directory"),
            (d.join("x.txt"), "unknown format .txt"),
            (d.join("x"), "(no extension)"),
        ] {
            let Err(e) = OutputFile::new("--out", &path) else {
                panic!("{} accepted", path.display());
            };
            let message = e.to_string();
            assert!(message.starts_with("--out "), "{message}");
            assert!(message.contains(&path.display().to_string()), "{message}");
            assert!(message.contains(says), "{message}");
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn missing_directories_are_created_and_files_replaced_whole() -> Result<()> {
        let d = dir("created");
        let path = d.join("a/b/metrics.csv");
        let out = OutputFile::new("--out", &path)?;
        assert_eq!(out.format(), Format::Csv);
        assert!(path.parent().is_some_and(Path::is_dir));
        assert!(!path.exists(), "checking writes nothing");
        out.write("one")?;
        out.write("two")?;
        assert_eq!(
            std::fs::read_to_string(&path).map_err(|e| Error::file(&path, e))?,
            "two"
        );
        let left: Vec<_> = std::fs::read_dir(d.join("a/b"))
            .map_err(|e| Error::file(&d, e))?
            .collect();
        assert_eq!(left.len(), 1, "no temporary file stays");
        let _ = std::fs::remove_dir_all(&d);
        Ok(())
    }
}
