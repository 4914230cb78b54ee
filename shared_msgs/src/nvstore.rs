//! Non-volatile state: the boot counter that makes every session id (and so
//! every AEAD nonce) unique across reboots, plus a few small named blobs
//! (e.g. the executor's last accepted command).
//!
//! [`next_session`] increments and persists the counter *before* the new
//! session id is used, so a crash can skip an id but never reuse one.
//! [`RamStore`] is the no_std in-memory store (tests, boards without flash);
//! `FileStore` (feature `std`) keeps each value in its own file, written
//! atomically (temp file, fsync, rename, fsync of the directory).

use core::fmt;

use heapless::Vec;

/// Largest blob one [`NvKey`] holds.
pub const NV_BLOB_MAX: usize = 256;
/// Blobs a [`RamStore`] holds.
pub const NV_SLOTS: usize = 4;

/// The persisted boot counter.
pub trait NvStore {
    type Error;
    /// The stored counter; 0 if nothing was ever stored.
    fn load_boot_counter(&mut self) -> Result<u32, Self::Error>;
    /// Persists the counter durably before returning.
    fn store_boot_counter(&mut self, v: u32) -> Result<(), Self::Error>;
}

/// Names of the persisted blobs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NvKey {
    /// The executor's last accepted command (and what it knows of its result).
    ExecutorState,
    /// Application-defined slot.
    User(u8),
}

/// Small named blobs, alongside the boot counter.
pub trait NvBlobStore: NvStore {
    /// Copies the blob into `buf`; `Ok(None)` if it was never written.
    fn read(&mut self, key: NvKey, buf: &mut [u8]) -> Result<Option<usize>, Self::Error>;
    /// Replaces the blob durably (at most [`NV_BLOB_MAX`] bytes).
    fn write(&mut self, key: NvKey, bytes: &[u8]) -> Result<(), Self::Error>;
}

/// [`next_session`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SessionIdError<E> {
    /// The store failed to load or persist the counter.
    Store(E),
    /// The boot counter reached u32::MAX: the key must be rotated.
    Exhausted,
}

impl<E: fmt::Display> fmt::Display for SessionIdError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SessionIdError::Store(e) => write!(f, "boot counter store: {e}"),
            SessionIdError::Exhausted => {
                f.write_str("boot counter exhausted (u32::MAX): rotate the link key")
            }
        }
    }
}

#[cfg(feature = "std")]
impl<E: std::error::Error + 'static> std::error::Error for SessionIdError<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SessionIdError::Store(e) => Some(e),
            SessionIdError::Exhausted => None,
        }
    }
}

/// The session id for this boot: the incremented boot counter, persisted
/// before it is returned. Never 0.
pub fn next_session<S: NvStore + ?Sized>(store: &mut S) -> Result<u32, SessionIdError<S::Error>> {
    let current = store.load_boot_counter().map_err(SessionIdError::Store)?;
    let next = current.checked_add(1).ok_or(SessionIdError::Exhausted)?;
    store
        .store_boot_counter(next)
        .map_err(SessionIdError::Store)?;
    Ok(next)
}

/// Errors of [`RamStore`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RamStoreError {
    /// A blob longer than [`NV_BLOB_MAX`].
    BlobTooLarge { len: usize },
    /// All [`NV_SLOTS`] are used by other keys.
    Full,
    /// The reader's buffer is shorter than the blob.
    BufferTooSmall { needed: usize, got: usize },
}

impl fmt::Display for RamStoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RamStoreError::BlobTooLarge { len } => {
                write!(f, "blob of {len} bytes exceeds {NV_BLOB_MAX}")
            }
            RamStoreError::Full => write!(f, "all {NV_SLOTS} blob slots are in use"),
            RamStoreError::BufferTooSmall { needed, got } => {
                write!(f, "buffer of {got} bytes, blob needs {needed}")
            }
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for RamStoreError {}

/// In-memory store (no_std): survives nothing but a session restart in tests.
#[derive(Clone, Debug, Default)]
pub struct RamStore {
    boot: u32,
    blobs: Vec<(NvKey, Vec<u8, NV_BLOB_MAX>), NV_SLOTS>,
}

impl RamStore {
    pub const fn new() -> Self {
        RamStore {
            boot: 0,
            blobs: Vec::new(),
        }
    }
    /// A store whose counter already reads `boot` (a device that booted before).
    pub const fn with_boot_counter(boot: u32) -> Self {
        RamStore {
            boot,
            blobs: Vec::new(),
        }
    }
}

impl NvStore for RamStore {
    type Error = RamStoreError;
    fn load_boot_counter(&mut self) -> Result<u32, RamStoreError> {
        Ok(self.boot)
    }
    fn store_boot_counter(&mut self, v: u32) -> Result<(), RamStoreError> {
        self.boot = v;
        Ok(())
    }
}

impl NvBlobStore for RamStore {
    fn read(&mut self, key: NvKey, buf: &mut [u8]) -> Result<Option<usize>, RamStoreError> {
        let Some((_, blob)) = self.blobs.iter().find(|(k, _)| *k == key) else {
            return Ok(None);
        };
        let got = buf.len();
        let dest = buf
            .get_mut(..blob.len())
            .ok_or(RamStoreError::BufferTooSmall {
                needed: blob.len(),
                got,
            })?;
        dest.copy_from_slice(blob);
        Ok(Some(blob.len()))
    }

    fn write(&mut self, key: NvKey, bytes: &[u8]) -> Result<(), RamStoreError> {
        let blob =
            Vec::from_slice(bytes).map_err(|_| RamStoreError::BlobTooLarge { len: bytes.len() })?;
        if let Some((_, slot)) = self.blobs.iter_mut().find(|(k, _)| *k == key) {
            *slot = blob;
            return Ok(());
        }
        self.blobs
            .push((key, blob))
            .map_err(|_| RamStoreError::Full)
    }
}

#[cfg(feature = "std")]
pub use file::{FileStore, FileStoreError};

#[cfg(feature = "std")]
mod file {
    //! The host's file-backed store.

    use std::fs;
    use std::io::{self, Write};
    use std::path::{Path, PathBuf};

    use super::{NV_BLOB_MAX, NvBlobStore, NvKey, NvStore};

    const BOOT_FILE: &str = "boot_counter";

    /// Errors of [`FileStore`], each naming the file.
    #[derive(Debug)]
    pub enum FileStoreError {
        Io {
            path: PathBuf,
            source: io::Error,
        },
        /// The file exists but does not hold what it should.
        Corrupt {
            path: PathBuf,
            reason: String,
        },
        BlobTooLarge {
            len: usize,
        },
        BufferTooSmall {
            path: PathBuf,
            needed: usize,
            got: usize,
        },
    }

    impl std::fmt::Display for FileStoreError {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            match self {
                FileStoreError::Io { path, source } => write!(f, "{}: {source}", path.display()),
                FileStoreError::Corrupt { path, reason } => {
                    write!(f, "{}: corrupt: {reason}", path.display())
                }
                FileStoreError::BlobTooLarge { len } => {
                    write!(f, "blob of {len} bytes exceeds {NV_BLOB_MAX}")
                }
                FileStoreError::BufferTooSmall { path, needed, got } => write!(
                    f,
                    "{}: blob of {needed} bytes does not fit a {got}-byte buffer",
                    path.display()
                ),
            }
        }
    }

    impl std::error::Error for FileStoreError {
        fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
            match self {
                FileStoreError::Io { source, .. } => Some(source),
                _ => None,
            }
        }
    }

    /// One directory, one file per value.
    #[derive(Debug, Clone)]
    pub struct FileStore {
        dir: PathBuf,
    }

    fn io_err(path: &Path) -> impl FnOnce(io::Error) -> FileStoreError + '_ {
        move |source| FileStoreError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    impl FileStore {
        /// Opens (creating if needed) the store directory.
        pub fn open(dir: impl Into<PathBuf>) -> Result<FileStore, FileStoreError> {
            let dir = dir.into();
            fs::create_dir_all(&dir).map_err(io_err(&dir))?;
            Ok(FileStore { dir })
        }

        pub fn dir(&self) -> &Path {
            &self.dir
        }

        /// Path of the boot counter file.
        pub fn boot_counter_path(&self) -> PathBuf {
            self.dir.join(BOOT_FILE)
        }

        fn blob_path(&self, key: NvKey) -> PathBuf {
            self.dir.join(match key {
                NvKey::ExecutorState => "exec.bin".to_string(),
                NvKey::User(n) => format!("user-{n:02x}.bin"),
            })
        }

        /// Reads a file; `None` if it does not exist.
        fn read_file(path: &Path) -> Result<Option<Vec<u8>>, FileStoreError> {
            match fs::read(path) {
                Ok(bytes) => Ok(Some(bytes)),
                Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
                Err(e) => Err(io_err(path)(e)),
            }
        }

        /// Atomic replace: write a temp file, fsync it, rename over, fsync the directory.
        fn write_atomic(&self, path: &Path, bytes: &[u8]) -> Result<(), FileStoreError> {
            let tmp = path.with_extension("tmp");
            {
                let mut f = fs::File::create(&tmp).map_err(io_err(&tmp))?;
                f.write_all(bytes).map_err(io_err(&tmp))?;
                f.sync_all().map_err(io_err(&tmp))?;
            }
            fs::rename(&tmp, path).map_err(io_err(path))?;
            fs::File::open(&self.dir)
                .and_then(|d| d.sync_all())
                .map_err(io_err(&self.dir))
        }
    }

    impl NvStore for FileStore {
        type Error = FileStoreError;

        fn load_boot_counter(&mut self) -> Result<u32, FileStoreError> {
            let path = self.boot_counter_path();
            let Some(bytes) = Self::read_file(&path)? else {
                return Ok(0);
            };
            let corrupt = |reason: String| FileStoreError::Corrupt {
                path: path.clone(),
                reason,
            };
            let text =
                std::str::from_utf8(&bytes).map_err(|_| corrupt("not UTF-8 text".to_string()))?;
            text.trim()
                .parse::<u32>()
                .map_err(|e| corrupt(format!("boot counter {:?}: {e}", text.trim())))
        }

        fn store_boot_counter(&mut self, v: u32) -> Result<(), FileStoreError> {
            let path = self.boot_counter_path();
            self.write_atomic(&path, format!("{v}\n").as_bytes())
        }
    }

    impl NvBlobStore for FileStore {
        fn read(&mut self, key: NvKey, buf: &mut [u8]) -> Result<Option<usize>, FileStoreError> {
            let path = self.blob_path(key);
            let Some(bytes) = Self::read_file(&path)? else {
                return Ok(None);
            };
            if bytes.len() > NV_BLOB_MAX {
                return Err(FileStoreError::Corrupt {
                    path,
                    reason: format!("{} bytes, more than {NV_BLOB_MAX}", bytes.len()),
                });
            }
            let got = buf.len();
            let Some(dest) = buf.get_mut(..bytes.len()) else {
                return Err(FileStoreError::BufferTooSmall {
                    path,
                    needed: bytes.len(),
                    got,
                });
            };
            dest.copy_from_slice(&bytes);
            Ok(Some(bytes.len()))
        }

        fn write(&mut self, key: NvKey, bytes: &[u8]) -> Result<(), FileStoreError> {
            if bytes.len() > NV_BLOB_MAX {
                return Err(FileStoreError::BlobTooLarge { len: bytes.len() });
            }
            let path = self.blob_path(key);
            self.write_atomic(&path, bytes)
        }
    }
}
