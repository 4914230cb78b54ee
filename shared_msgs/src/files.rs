//! Bounded file reads for every host program (std only).
//!
//! Every file an operator names (mission, graph, agent config, key, image,
//! journal, scenario) is read through [`read_capped`]: a size cap per kind of
//! file, checked before and while reading, so that `graph = "/dev/zero"` or a
//! 4 GB file is refused with an error naming the file instead of exhausting
//! memory. The caps are named constants here, in one place.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Mission TOML files.
pub const MAX_MISSION_FILE: u64 = 1 << 20;
/// Graph files (GeoJSON, CTP benchmark format).
pub const MAX_GRAPH_FILE: u64 = 64 << 20;
/// Agent and scenario configuration files.
pub const MAX_CONFIG_FILE: u64 = 1 << 20;
/// Key files (link keys, signing keys): a few hundred bytes at most.
pub const MAX_KEY_FILE: u64 = 4 << 10;
/// Firmware images and the binaries inside them.
pub const MAX_IMAGE_FILE: u64 = 256 << 20;
/// The base station's journal.
pub const MAX_JOURNAL_FILE: u64 = 1 << 30;

/// Why a bounded read failed. Always names the file.
#[derive(Debug)]
pub enum FileError {
    /// The file could not be opened or read.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file holds more than `cap` bytes (checked while reading, so devices
    /// and growing files are caught too).
    TooLarge { path: PathBuf, cap: u64 },
    /// The file is not valid UTF-8 (text reads only).
    NotUtf8 { path: PathBuf },
    /// A secret (key) file that its group or others may read or write, as ssh
    /// refuses it; `mode` is the file's permission bits.
    Permissions { path: PathBuf, mode: u32 },
}

impl FileError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            FileError::Io { path, .. }
            | FileError::TooLarge { path, .. }
            | FileError::NotUtf8 { path }
            | FileError::Permissions { path, .. } => path,
        }
    }
}

impl FileError {
    /// The error as an `io::Error`: an IO failure's own, else one that keeps
    /// this error (and its file name) as its message.
    pub fn into_io(self) -> std::io::Error {
        match self {
            FileError::Io { source, .. } => source,
            other => std::io::Error::other(other.to_string()),
        }
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FileError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            FileError::TooLarge { path, cap } => write!(
                f,
                "{}: file is larger than the {cap}-byte limit for this kind of file",
                path.display()
            ),
            FileError::NotUtf8 { path } => write!(f, "{}: file is not valid UTF-8", path.display()),
            FileError::Permissions { path, mode } => write!(
                f,
                "{}: permissions {mode:04o} are too open: a key file must not be accessible \
                 by group or others (chmod 600 {})",
                path.display(),
                path.display()
            ),
        }
    }
}

impl std::error::Error for FileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FileError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads at most `cap` bytes of `path`; a longer file is refused with
/// [`FileError::TooLarge`] after reading at most `cap + 1` bytes.
pub fn read_capped(path: &Path, cap: u64) -> Result<Vec<u8>, FileError> {
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    read_capped_from(file, path, cap)
}

/// [`read_capped`] for an already open reader (e.g. a descriptor that is then
/// verified and executed as it is); `path` names it in errors.
pub fn read_capped_from(reader: impl Read, path: &Path, cap: u64) -> Result<Vec<u8>, FileError> {
    let mut buf = Vec::new();
    reader
        .take(cap.saturating_add(1))
        .read_to_end(&mut buf)
        .map_err(|source| FileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    if buf.len() as u64 > cap {
        return Err(FileError::TooLarge {
            path: path.to_path_buf(),
            cap,
        });
    }
    Ok(buf)
}

/// Reads a secret (a key file): refused unless only its owner may access it
/// (no group or other permission bits, as ssh requires of private keys), then
/// read as [`read_capped`] does from the same open descriptor.
pub fn read_secret_capped(path: &Path, cap: u64) -> Result<Vec<u8>, FileError> {
    use std::os::unix::fs::PermissionsExt;
    let io = |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mode = file.metadata().map_err(io)?.permissions().mode() & 0o7777;
    if mode & 0o077 != 0 {
        return Err(FileError::Permissions {
            path: path.to_path_buf(),
            mode,
        });
    }
    read_capped_from(file, path, cap)
}

/// [`read_capped`] as UTF-8 text.
pub fn read_text_capped(path: &Path, cap: u64) -> Result<String, FileError> {
    String::from_utf8(read_capped(path, cap)?).map_err(|_| FileError::NotUtf8 {
        path: path.to_path_buf(),
    })
}

/// Replaces `path` with `bytes` atomically: a temporary file in the same
/// directory, written and synced, renamed over `path`, then the directory
/// synced. A crash leaves the old file or the new one, never a torn one.
/// The error names the file it is about.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    use std::io::Write;
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| FileError::Io { path: p, source }
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map_or_else(|| "file".into(), |n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::File::create(&tmp)
        .and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        })
        .map_err(io(&tmp));
    if let Err(e) = written.and_then(|()| std::fs::rename(&tmp, path).map_err(io(path))) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    // The rename is durable once the directory is; a directory that cannot be
    // opened for syncing (some filesystems) leaves it to the OS.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_atomic_write_replaces_the_file_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.toml");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "no temporary file is left");
        let e = write_atomic(&dir.path().join("no/such/dir/x"), b"").unwrap_err();
        assert!(e.to_string().contains("no/such/dir"), "{e}");
    }

    #[test]
    fn device_without_end_is_refused_by_the_cap() {
        let err = read_capped(Path::new("/dev/zero"), 1024).unwrap_err();
        assert!(
            matches!(err, FileError::TooLarge { cap: 1024, .. }),
            "{err}"
        );
        assert!(err.to_string().starts_with("/dev/zero: "), "{err}");
    }

    #[test]
    fn file_at_the_cap_is_read_and_one_byte_more_is_not() {
        let dir = std::env::temp_dir().join(format!("outrider-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f");
        std::fs::write(&p, [7u8; 16]).unwrap();
        assert_eq!(read_capped(&p, 16).unwrap().len(), 16);
        assert!(matches!(
            read_capped(&p, 15),
            Err(FileError::TooLarge { cap: 15, .. })
        ));
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(matches!(
            read_text_capped(&p, 16),
            Err(FileError::NotUtf8 { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn secret_readable_by_others_is_refused() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("outrider-secret-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("k.key");
        std::fs::write(&p, b"secret").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o644)).unwrap();
        let err = read_secret_capped(&p, 64).unwrap_err();
        assert!(
            matches!(err, FileError::Permissions { mode: 0o644, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("0644"), "{err}");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        assert!(matches!(
            read_secret_capped(&p, 64),
            Err(FileError::Permissions { mode: 0o640, .. })
        ));
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(read_secret_capped(&p, 64).unwrap(), b"secret");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = read_capped(Path::new("/nonexistent/outrider.toml"), 10).unwrap_err();
        assert!(
            err.to_string().starts_with("/nonexistent/outrider.toml: "),
            "{err}"
        );
    }
}
