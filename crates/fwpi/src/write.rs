//! The one way fwpi writes a file: whole or not at all, never over something that is not a file.
//!
//! Every file the project writes (agent files, `fwpi fit --out`, `fwpi simulate --out`, a study's
//! `study.json`, `cargo xtask report`'s summary, report and figures) goes through
//! [`write_atomic`]: the bytes go to a temporary file of a unique name in the target's directory,
//! which is renamed over the target once it is complete. Concurrent writers of one path each
//! rename their own complete file (the last one wins; nobody sees a mix), a full disk or a kill
//! leaves the previous file intact, and the temporary file is removed on every error.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{FwpiError, Result};

fn refused(path: &Path, why: String) -> FwpiError {
    FwpiError::io(path, std::io::Error::other(why))
}

/// The directory a file `path` lives in (`.` for a bare name).
fn directory_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn temporary_in(path: &Path, dir: &Path) -> Result<tempfile::NamedTempFile> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // A file other programs read, as `File::create` makes it (the umask applies), not the
    // owner-only mode of a temporary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    builder.tempfile_in(dir).map_err(|e| {
        FwpiError::io(
            dir,
            std::io::Error::new(
                e.kind(),
                format!("cannot create a file in this directory ({e})"),
            ),
        )
    })
}

/// Checks, before any work, that [`write_atomic`] can write `path`: it names a file, it is a
/// regular file if it exists (a FIFO, a device or a directory is refused, never replaced), and
/// its directory exists and takes a new file (one is created and removed).
pub fn check_output(path: &Path) -> Result<()> {
    if path.file_name().is_none() {
        return Err(refused(path, "not a file name".into()));
    }
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => {
            let kind = if m.is_dir() {
                "a directory"
            } else {
                "not a regular file (a FIFO, a device or a socket)"
            };
            return Err(refused(
                path,
                format!("exists and is {kind}: refusing to replace it"),
            ));
        }
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(FwpiError::io(path, e)),
    }
    let dir = directory_of(path);
    match std::fs::metadata(&dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(refused(&dir, "is not a directory".into())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // NotFound, as the operating system said: a caller (Python) can branch on it.
            return Err(FwpiError::io(
                &dir,
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "the output directory does not exist",
                ),
            ));
        }
        Err(e) => return Err(FwpiError::io(&dir, e)),
    }
    // Dropping the probe removes it.
    temporary_in(path, &dir).map(drop)
}

/// Writes `bytes` to `path` whole or not at all: [`check_output`], then a temporary file of a
/// unique name beside `path`, written, synced and renamed over it. On any error the temporary
/// file is removed and `path` is as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    check_output(path)?;
    let mut tmp = temporary_in(path, &directory_of(path))?;
    let tmp_path = tmp.path().to_path_buf();
    tmp.write_all(bytes)
        .and_then(|()| tmp.as_file().sync_all())
        .map_err(|e| FwpiError::io(&tmp_path, e))?;
    tmp.persist(path)
        .map(drop)
        .map_err(|e| FwpiError::io(path, e.error))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("fwpi-write-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn writes_replace_whole_files_and_leave_nothing_behind() {
        let dir = scratch("replace");
        let path = dir.join("a.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert!(leftovers(&dir).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_missing_directory_is_refused_before_anything_is_written() {
        let dir = scratch("missing");
        let err = check_output(&dir.join("no/such/dir/agent.json")).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("does not exist"), "{text}");
        assert!(!text.contains(".tmp"), "{text}");
        assert!(
            matches!(&err, FwpiError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound),
            "{err:?}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_directory_or_a_device_is_never_replaced() {
        let dir = scratch("device");
        let err = write_atomic(&dir, b"x").unwrap_err().to_string();
        assert!(err.contains("directory"), "{err}");
        #[cfg(unix)]
        {
            let err = write_atomic(Path::new("/dev/null"), b"x").unwrap_err();
            assert!(err.to_string().contains("not a regular file"), "{err}");
            assert!(!std::fs::metadata("/dev/null").unwrap().is_file());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn parallel_writers_of_one_path_never_mix() {
        let dir = scratch("race");
        let path = dir.join("out.json");
        let texts: Vec<String> = (0..8)
            .map(|w| {
                let values: Vec<usize> = (0..2000 + 997 * w).collect();
                serde_json::to_string(&(w, values)).unwrap()
            })
            .collect();
        for _round in 0..5 {
            std::thread::scope(|s| {
                for text in &texts {
                    let path = &path;
                    s.spawn(move || {
                        for _ in 0..5 {
                            write_atomic(path, text.as_bytes()).unwrap();
                            // Every read sees one writer's whole file.
                            let read = std::fs::read_to_string(path).unwrap();
                            let (w, values): (usize, Vec<usize>) =
                                serde_json::from_str(&read).unwrap();
                            assert_eq!(values.len(), 2000 + 997 * w);
                        }
                    });
                }
            });
        }
        assert!(leftovers(&dir).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
