//! Ed25519 signing keys on disk: the private key as 64 hex characters in a
//! file readable only by its owner (0600), the public key as 64 hex characters.
//!
//! Reading a private key refuses a file its group or others may access (as ssh
//! does), and no error ever quotes a key file's contents: a malformed key is
//! described by its length and character classes only, since a mangled
//! private key is still mostly key material.

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use ed25519_dalek::{SigningKey, VerifyingKey};
use shared_msgs::files::{self, FileError, MAX_KEY_FILE};

/// Why an image-signing key file (the Ed25519 private key or its public half)
/// could not be read or written. Link keys are `shared_msgs::keyfile`'s.
#[derive(Debug, thiserror::Error)]
pub enum SigningKeyError {
    /// Unreadable, too large, or (private keys) too open; names the file.
    #[error("cannot use key file {0}")]
    File(#[from] FileError),
    #[error("{path}: cannot write key file: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `found` describes the contents without quoting them.
    #[error("{path}: expected 64 hex characters (32 bytes), found {found}")]
    Format { path: PathBuf, found: String },
    #[error("{path}: not a valid Ed25519 public key")]
    NotAPoint { path: PathBuf },
    #[error("{path} already exists; refusing to overwrite a key")]
    Exists { path: PathBuf },
    #[error("cannot get randomness from the OS: {0}")]
    Random(std::io::Error),
}

/// What is wrong with a key file's text, without any of its characters.
fn describe_malformed(text: &str) -> String {
    let chars = text.chars().count();
    let not_hex = text.chars().filter(|c| !c.is_ascii_hexdigit()).count();
    if not_hex == 0 {
        format!("{chars} hex characters")
    } else {
        format!("{chars} characters, {not_hex} of them not hex digits")
    }
}

/// Why a key file did not decode; never includes its contents.
fn malformed(path: &Path, bytes: &[u8]) -> SigningKeyError {
    let found = match std::str::from_utf8(bytes) {
        Ok(text) => describe_malformed(text.trim()),
        Err(_) => format!("{} bytes that are not UTF-8 text", bytes.len()),
    };
    SigningKeyError::Format {
        path: path.into(),
        found,
    }
}

fn decode_32(path: &Path, bytes: &[u8]) -> Result<[u8; 32], SigningKeyError> {
    let text = std::str::from_utf8(bytes).map_err(|_| malformed(path, bytes))?;
    let mut out = [0u8; 32];
    hex::decode_to_slice(text.trim(), &mut out).map_err(|_| malformed(path, bytes))?;
    Ok(out)
}

/// Reads a private signing key; refused if its group or others may access it.
pub fn read_signing_key(path: &Path) -> Result<SigningKey, SigningKeyError> {
    let bytes = files::read_secret_capped(path, MAX_KEY_FILE)?;
    Ok(SigningKey::from_bytes(&decode_32(path, &bytes)?))
}

/// Reads a public key (may be world-readable).
pub fn read_public_key(path: &Path) -> Result<VerifyingKey, SigningKeyError> {
    let bytes = files::read_capped(path, MAX_KEY_FILE)?;
    VerifyingKey::from_bytes(&decode_32(path, &bytes)?)
        .map_err(|_| SigningKeyError::NotAPoint { path: path.into() })
}

/// Creates `path` with `mode` (never an existing file) holding `text`; a file
/// left half-written by a failure is removed.
fn write_new(path: &Path, text: &str, mode: u32) -> Result<(), SigningKeyError> {
    use std::os::unix::fs::OpenOptionsExt;
    let err = |source| SigningKeyError::Write {
        path: path.into(),
        source,
    };
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(err)?;
    if let Err(e) = f.write_all(text.as_bytes()).and_then(|_| f.sync_all()) {
        drop(f);
        let _ = fs::remove_file(path);
        return Err(err(e));
    }
    Ok(())
}

/// Creates a new key pair: `private` (mode 0600) and `public` (0644).
pub fn keygen(private: &Path, public: &Path) -> Result<VerifyingKey, SigningKeyError> {
    for p in [private, public] {
        if p.exists() {
            return Err(SigningKeyError::Exists { path: p.into() });
        }
    }
    let mut seed = [0u8; 32];
    fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut seed))
        .map_err(SigningKeyError::Random)?;
    let sk = SigningKey::from_bytes(&seed);
    write_new(private, &format!("{}\n", hex::encode(sk.to_bytes())), 0o600)?;
    let public_text = format!("{}\n", hex::encode(sk.verifying_key().to_bytes()));
    if let Err(e) = write_new(public, &public_text, 0o644) {
        // Half a key pair is of no use: do not leave the private half behind.
        let _ = fs::remove_file(private);
        return Err(e);
    }
    Ok(sk.verifying_key())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn malformed_keys_are_described_without_their_contents() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k");
        for (text, expect) in [
            ("c0ffee42", "8 hex characters"),
            (
                "s3cr3t-passphrase",
                "17 characters, 11 of them not hex digits",
            ),
        ] {
            fs::write(&p, text).unwrap();
            fs::set_permissions(&p, fs::Permissions::from_mode(0o600)).unwrap();
            let err = read_signing_key(&p).unwrap_err().to_string();
            assert!(err.ends_with(expect), "{err}");
            assert!(!err.contains("c0ffee") && !err.contains("s3cr3t"), "{err}");
        }
        fs::write(&p, [0xff; 64]).unwrap();
        let err = read_public_key(&p).unwrap_err().to_string();
        assert!(err.ends_with("64 bytes that are not UTF-8 text"), "{err}");
    }

    #[test]
    fn keygen_writes_0600_and_0644_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let (sk, pk) = (dir.path().join("s.key"), dir.path().join("s.pub"));
        let made = keygen(&sk, &pk).unwrap();
        let mode = |p: &Path| fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&sk), 0o600);
        assert_eq!(mode(&pk), 0o644);
        assert_eq!(read_public_key(&pk).unwrap(), made);
        assert_eq!(read_signing_key(&sk).unwrap().verifying_key(), made);
        assert!(matches!(
            keygen(&sk, &dir.path().join("other.pub")),
            Err(SigningKeyError::Exists { .. })
        ));
    }
}
