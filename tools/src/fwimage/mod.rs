//! `fwimage`: build, inspect and verify signed firmware images.
//!
//! - [`format`]: the container layout and its parser;
//! - [`keys`]: Ed25519 key files.

pub mod format;
pub mod keys;

use ed25519_dalek::{Signature, Signer, SigningKey, VerifyingKey};

pub use format::{Image, ImageError, ImageHeader};

/// What goes into an image besides the payload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BuildInfo {
    pub firmware_version: String,
    pub security_counter: Option<u32>,
    pub target: String,
    pub build_id: String,
    pub created_unix: u64,
    pub config: String,
}

/// The anti-rollback counter implied by a semver version: MAJOR·10⁶ + MINOR·10³ + PATCH.
pub fn security_counter_of(version: &str) -> Option<u32> {
    let core = version.split(['-', '+']).next()?;
    let mut parts = core.split('.').map(|p| p.parse::<u32>().ok());
    let (ma, mi, pa) = (parts.next()??, parts.next()??, parts.next()??);
    if parts.next().is_some() || mi >= 1000 || pa >= 1000 || ma > 4000 {
        return None;
    }
    Some(ma * 1_000_000 + mi * 1000 + pa)
}

/// Builds and signs an image.
pub fn build(payload: &[u8], info: &BuildInfo, key: &SigningKey) -> Result<Vec<u8>, ImageError> {
    format::check_config(&info.config)?;
    let security_counter = match info.security_counter {
        Some(c) => c,
        None => security_counter_of(&info.firmware_version).ok_or_else(|| {
            ImageError::Header(format!(
                "firmware version `{}` is not MAJOR.MINOR.PATCH",
                info.firmware_version
            ))
        })?,
    };
    let header = ImageHeader {
        firmware_version: info.firmware_version.clone(),
        security_counter,
        target: info.target.clone(),
        build_id: info.build_id.clone(),
        created_unix: info.created_unix,
        payload_len: payload.len() as u64,
        payload_sha256: format::sha256_hex(payload),
        config: info.config.clone(),
    };
    let mut bytes = format::signed_bytes(&header, payload);
    let sig = key.sign(&bytes);
    bytes.extend_from_slice(&sig.to_bytes());
    Ok(bytes)
}

/// What a verifier insists on beyond hash and signature.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Policy {
    /// Required target triple.
    pub target: Option<String>,
    /// Lowest acceptable security counter.
    pub min_security_counter: Option<u32>,
}

/// Parses and fully verifies an image: framing, payload hash, signature, config, policy.
pub fn verify(bytes: &[u8], key: &VerifyingKey, policy: &Policy) -> Result<Image, ImageError> {
    let image = Image::parse(bytes)?;
    let actual = format::sha256_hex(&image.payload);
    if actual != image.header.payload_sha256 {
        return Err(ImageError::PayloadHash {
            expected: image.header.payload_sha256.clone(),
            actual,
        });
    }
    let sig = Signature::from_bytes(&image.signature);
    key.verify_strict(&bytes[..image.signed_len], &sig)
        .map_err(|_| ImageError::Signature)?;
    format::check_config(&image.header.config)?;
    if let Some(t) = &policy.target
        && *t != image.header.target
    {
        return Err(ImageError::WrongTarget {
            image: image.header.target.clone(),
            expected: t.clone(),
        });
    }
    if let Some(min) = policy.min_security_counter
        && image.header.security_counter < min
    {
        return Err(ImageError::Rollback {
            image: image.header.security_counter,
            minimum: min,
        });
    }
    Ok(image)
}

/// Human-readable header, as `fwimage inspect` prints it.
pub fn describe(h: &ImageHeader) -> String {
    format!(
        "firmware version  {}\nsecurity counter  {}\ntarget            {}\nbuild id          {}\ncreated (unix)    {}\npayload           {} bytes, sha256 {}\nconfiguration:\n{}",
        h.firmware_version,
        h.security_counter,
        h.target,
        h.build_id,
        h.created_unix,
        h.payload_len,
        h.payload_sha256,
        h.config
            .lines()
            .map(|l| format!("  {l}"))
            .collect::<Vec<_>>()
            .join("\n")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(seed: u8) -> SigningKey {
        SigningKey::from_bytes(&[seed; 32])
    }
    fn info() -> BuildInfo {
        BuildInfo {
            firmware_version: "0.3.1".into(),
            security_counter: None,
            target: "x86_64-unknown-linux-gnu".into(),
            build_id: "abc123".into(),
            created_unix: 1_700_000_000,
            config:
                "id = \"jackal\"\nkey_file = \"/etc/outrider/jackal.key\"\n[limits]\nmax_v = 2.0\n"
                    .into(),
        }
    }

    #[test]
    fn build_then_verify_round_trips() {
        let img = build(b"\x7fELF payload", &info(), &key(1)).unwrap();
        let v = verify(&img, &key(1).verifying_key(), &Policy::default()).unwrap();
        assert_eq!(v.payload, b"\x7fELF payload");
        assert_eq!(v.header.security_counter, 3001);
        assert!(describe(&v.header).contains("target            x86_64-unknown-linux-gnu"));
    }

    #[test]
    fn every_single_byte_corruption_is_refused() {
        let img = build(&[0xAB; 300], &info(), &key(1)).unwrap();
        let pk = key(1).verifying_key();
        for i in 0..img.len() {
            let mut bad = img.clone();
            bad[i] ^= 0x01;
            assert!(
                verify(&bad, &pk, &Policy::default()).is_err(),
                "flip at byte {i} accepted"
            );
        }
        for cut in [0, 7, 13, 40, img.len() - 65, img.len() - 1] {
            assert!(
                verify(&img[..cut], &pk, &Policy::default()).is_err(),
                "truncation at {cut} accepted"
            );
        }
    }

    #[test]
    fn wrong_key_target_and_rollback_are_refused() {
        let img = build(b"fw", &info(), &key(1)).unwrap();
        assert_eq!(
            verify(&img, &key(2).verifying_key(), &Policy::default()).unwrap_err(),
            ImageError::Signature
        );
        let p = Policy {
            target: Some("aarch64-unknown-linux-gnu".into()),
            ..Policy::default()
        };
        assert!(matches!(
            verify(&img, &key(1).verifying_key(), &p),
            Err(ImageError::WrongTarget { .. })
        ));
        let p = Policy {
            min_security_counter: Some(3002),
            ..Policy::default()
        };
        assert!(matches!(
            verify(&img, &key(1).verifying_key(), &p),
            Err(ImageError::Rollback {
                image: 3001,
                minimum: 3002
            })
        ));
    }

    #[test]
    fn a_config_with_a_link_key_is_refused_at_build() {
        let mut i = info();
        i.config.push_str("[link]\nkey = \"00ff\"\n");
        assert_eq!(
            build(b"fw", &i, &key(1)).unwrap_err(),
            ImageError::KeyInConfig("link.key".into())
        );
    }

    #[test]
    fn security_counter_from_semver() {
        assert_eq!(security_counter_of("1.2.3"), Some(1_002_003));
        assert_eq!(security_counter_of("0.1.0-rc1"), Some(1000));
        assert_eq!(security_counter_of("1.2"), None);
        assert_eq!(security_counter_of("x.y.z"), None);
    }
}
