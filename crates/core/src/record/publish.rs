//! Publishing a finished log: the `.part` file it is written as, and the first free name it
//! is linked to, never replacing a file.

use std::path::{Path, PathBuf};

/// How many suffixed names ([`candidates`]) are tried before giving up.
pub(super) const NAME_ATTEMPTS: usize = 10_000;

/// `path` with `.part` appended to its file name.
pub fn part_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".part");
    PathBuf::from(name)
}

/// `path`, then `STEM-1.EXT`, `STEM-2.EXT`, … beside it.
pub(super) fn candidates(path: &Path) -> impl Iterator<Item = PathBuf> + '_ {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned());
    let stem = stem.unwrap_or_default();
    (0..NAME_ATTEMPTS).map(move |k| {
        if k == 0 {
            return path.to_path_buf();
        }
        let name = match &ext {
            Some(ext) => format!("{stem}-{k}.{ext}"),
            None => format!("{stem}-{k}"),
        };
        path.with_file_name(name)
    })
}

/// Publishes the finished `part` under the first free name of [`candidates`]`(path)`,
/// never replacing a file.
pub(super) fn publish(part: &Path, path: &Path) -> std::io::Result<PathBuf> {
    let mut last = None;
    for candidate in candidates(path) {
        match std::fs::hard_link(part, &candidate) {
            Ok(()) => {
                // The log is complete under `candidate`; a `.part` left beside it (if this
                // removal fails) is a second name of the same finished file, not damage.
                let _ = std::fs::remove_file(part);
                return Ok(candidate);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(e),
            // A file system without hard links: rename, which cannot refuse an existing
            // target, so check first (a file appearing between the two is replaced).
            Err(_) if !candidate.exists() && !part_path(&candidate).exists() => {
                std::fs::rename(part, &candidate)?;
                return Ok(candidate);
            }
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other("no free name")))
}
