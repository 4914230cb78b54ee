//! The firmware image format: a signed, self-describing container for one
//! `agent_fw` build and the configuration of the robot it is for.
//!
//! Layout (all integers little-endian), in the spirit of MCUboot's image header:
//!
//! | bytes | field |
//! | --- | --- |
//! | 8 | magic `OUTRFW\r\n` |
//! | 2 | format version ([`FORMAT_VERSION`]) |
//! | 4 | header length `h` |
//! | h | header: JSON of [`ImageHeader`] (printable by any tool) |
//! | n | payload: the executable (`n = header.payload_len`) |
//! | 64 | Ed25519 signature over every byte before it |
//!
//! The header carries the SHA-256 of the payload, so `verify` checks both that
//! the bytes are whole and that the signer made them. The link key is never in
//! an image: it is provisioned separately.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// First bytes of every image.
pub const MAGIC: [u8; 8] = *b"OUTRFW\r\n";
/// Version of this layout.
pub const FORMAT_VERSION: u16 = 1;
/// Bytes of the Ed25519 signature trailer.
pub const SIGNATURE_LEN: usize = 64;
/// Upper bound on the header, so a corrupt length cannot make us allocate gigabytes.
pub const MAX_HEADER_LEN: usize = 64 * 1024;
const PREFIX_LEN: usize = 8 + 2 + 4;

/// Everything the image says about itself.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageHeader {
    /// Firmware version (from Cargo), semver `MAJOR.MINOR.PATCH`.
    pub firmware_version: String,
    /// Anti-rollback counter: a target refuses an image below the one it confirmed.
    pub security_counter: u32,
    /// Target triple the payload was built for.
    pub target: String,
    /// Build id (git commit, or "unknown").
    pub build_id: String,
    /// Creation time, seconds since the Unix epoch.
    pub created_unix: u64,
    pub payload_len: u64,
    /// SHA-256 of the payload, hex.
    pub payload_sha256: String,
    /// The agent's configuration (TOML text: id, vehicle limits, link settings; never the key).
    pub config: String,
}

/// Why an image could not be read or trusted.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ImageError {
    #[error("not a firmware image (bad magic)")]
    BadMagic,
    #[error("image format version {0} is not supported (this tool reads {FORMAT_VERSION})")]
    FormatVersion(u16),
    #[error("image is truncated: {0}")]
    Truncated(&'static str),
    #[error("image header is unreadable: {0}")]
    Header(String),
    #[error("image has {0} trailing bytes after the signature")]
    Trailing(usize),
    #[error("payload hash mismatch: header says {expected}, payload is {actual}")]
    PayloadHash { expected: String, actual: String },
    #[error(
        "signature does not verify with the trusted public key (tampered, or signed by another key)"
    )]
    Signature,
    #[error("image is for target `{image}`, this robot is `{expected}`")]
    WrongTarget { image: String, expected: String },
    #[error(
        "image security counter {image} is older than the allowed minimum {minimum} (anti-rollback)"
    )]
    Rollback { image: u32, minimum: u32 },
    #[error("configuration in the image is not valid TOML: {0}")]
    Config(String),
    #[error(
        "configuration in the image contains a link key (`{0}`): keys are provisioned separately"
    )]
    KeyInConfig(String),
}

/// A parsed (not yet verified) image.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    pub header: ImageHeader,
    pub payload: Vec<u8>,
    pub signature: [u8; SIGNATURE_LEN],
    /// The bytes the signature covers.
    pub signed_len: usize,
}

/// SHA-256 as lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

/// Refuses configurations that carry link key material.
pub fn check_config(config: &str) -> Result<(), ImageError> {
    let table: toml::Table = config
        .parse()
        .map_err(|e: toml::de::Error| ImageError::Config(e.to_string()))?;
    fn walk(t: &toml::Table, path: &str) -> Result<(), ImageError> {
        for (k, v) in t {
            let here = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            let lower = k.to_ascii_lowercase();
            if (lower == "key" || lower.ends_with("_key") || lower == "secret")
                && !lower.ends_with("key_file")
            {
                return Err(ImageError::KeyInConfig(here));
            }
            if let toml::Value::Table(inner) = v {
                walk(inner, &here)?;
            }
        }
        Ok(())
    }
    walk(&table, "")
}

/// Serialises header and payload into the bytes to be signed.
pub fn signed_bytes(header: &ImageHeader, payload: &[u8]) -> Vec<u8> {
    let h = serde_json::to_vec_pretty(header).unwrap_or_default();
    let mut out = Vec::with_capacity(PREFIX_LEN + h.len() + payload.len() + SIGNATURE_LEN);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(h.len() as u32).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(payload);
    out
}

impl Image {
    /// Parses the container; checks framing only (see [`crate::fwimage::verify`]).
    pub fn parse(bytes: &[u8]) -> Result<Image, ImageError> {
        if bytes.len() < 8 || bytes[..8] != MAGIC {
            return Err(ImageError::BadMagic);
        }
        if bytes.len() < PREFIX_LEN {
            return Err(ImageError::Truncated("prefix"));
        }
        let version = u16::from_le_bytes([bytes[8], bytes[9]]);
        if version != FORMAT_VERSION {
            return Err(ImageError::FormatVersion(version));
        }
        let hlen = u32::from_le_bytes([bytes[10], bytes[11], bytes[12], bytes[13]]) as usize;
        if hlen > MAX_HEADER_LEN {
            return Err(ImageError::Header(format!(
                "header length {hlen} exceeds {MAX_HEADER_LEN}"
            )));
        }
        let hend = PREFIX_LEN + hlen;
        let hbytes = bytes
            .get(PREFIX_LEN..hend)
            .ok_or(ImageError::Truncated("header"))?;
        let header: ImageHeader =
            serde_json::from_slice(hbytes).map_err(|e| ImageError::Header(e.to_string()))?;
        let plen =
            usize::try_from(header.payload_len).map_err(|_| ImageError::Truncated("payload"))?;
        let pend = hend
            .checked_add(plen)
            .ok_or(ImageError::Truncated("payload"))?;
        let payload = bytes
            .get(hend..pend)
            .ok_or(ImageError::Truncated("payload"))?;
        let sig = bytes
            .get(pend..pend + SIGNATURE_LEN)
            .ok_or(ImageError::Truncated("signature"))?;
        if bytes.len() > pend + SIGNATURE_LEN {
            return Err(ImageError::Trailing(bytes.len() - pend - SIGNATURE_LEN));
        }
        let mut signature = [0u8; SIGNATURE_LEN];
        signature.copy_from_slice(sig);
        Ok(Image {
            header,
            payload: payload.to_vec(),
            signature,
            signed_len: pend,
        })
    }
}
