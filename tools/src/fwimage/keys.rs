//! Ed25519 signing keys on disk: the private key as 64 hex characters in a
//! file readable only by its owner (0600), the public key as 64 hex characters.

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use ed25519_dalek::{SigningKey, VerifyingKey};

#[derive(Debug, thiserror::Error)]
pub enum KeyFileError {
    #[error("{path}: cannot read key file: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write key file: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: expected 64 hex characters (32 bytes), found {found}")]
    Format { path: PathBuf, found: String },
    #[error("{path}: not a valid Ed25519 public key")]
    NotAPoint { path: PathBuf },
    #[error("{path} already exists; refusing to overwrite a key")]
    Exists { path: PathBuf },
    #[error("cannot get randomness from the OS: {0}")]
    Random(std::io::Error),
}

fn read_32(path: &Path) -> Result<[u8; 32], KeyFileError> {
    let text = fs::read_to_string(path).map_err(|source| KeyFileError::Read {
        path: path.into(),
        source,
    })?;
    let t = text.trim();
    let bytes = hex::decode(t)
        .ok()
        .filter(|b| b.len() == 32)
        .ok_or_else(|| KeyFileError::Format {
            path: path.into(),
            found: if t.len() > 80 {
                format!("{} characters", t.len())
            } else {
                format!("{t:?}")
            },
        })?;
    let mut out = [0u8; 32];
    out.copy_from_slice(&bytes);
    Ok(out)
}

pub fn read_signing_key(path: &Path) -> Result<SigningKey, KeyFileError> {
    Ok(SigningKey::from_bytes(&read_32(path)?))
}

pub fn read_public_key(path: &Path) -> Result<VerifyingKey, KeyFileError> {
    VerifyingKey::from_bytes(&read_32(path)?)
        .map_err(|_| KeyFileError::NotAPoint { path: path.into() })
}

/// Creates a new key pair: `private` (mode 0600) and `public`.
pub fn keygen(private: &Path, public: &Path) -> Result<VerifyingKey, KeyFileError> {
    for p in [private, public] {
        if p.exists() {
            return Err(KeyFileError::Exists { path: p.into() });
        }
    }
    let mut seed = [0u8; 32];
    fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut seed))
        .map_err(KeyFileError::Random)?;
    let sk = SigningKey::from_bytes(&seed);
    let write = |path: &Path, text: String, mode: u32| -> Result<(), KeyFileError> {
        use std::os::unix::fs::OpenOptionsExt;
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(mode)
            .open(path)
            .map_err(|source| KeyFileError::Write {
                path: path.into(),
                source,
            })?;
        f.write_all(text.as_bytes())
            .and_then(|_| f.sync_all())
            .map_err(|source| KeyFileError::Write {
                path: path.into(),
                source,
            })
    };
    write(private, format!("{}\n", hex::encode(sk.to_bytes())), 0o600)?;
    write(
        public,
        format!("{}\n", hex::encode(sk.verifying_key().to_bytes())),
        0o644,
    )?;
    Ok(sk.verifying_key())
}
