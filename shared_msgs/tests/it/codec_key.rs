//! Link key parsing, the redacted `Debug` of every key type, and keys
//! zeroized on drop.

use std::mem::{MaybeUninit, size_of};

use shared_msgs::AgentId;
use shared_msgs::frame::{KeyError, LinkKey, Role, SessionKeys};

const HEX: &str = "00112233445566778899aabbccddeeffFFEEDDCCBBAA99887766554433221100";

#[test]
fn parses_64_hex_digits_with_surrounding_whitespace() {
    let k = LinkKey::from_hex(&format!("  {HEX}\n")).unwrap();
    assert_eq!(k.expose_secret()[..3], [0x00, 0x11, 0x22]);
    assert_eq!(k.expose_secret()[16], 0xff);
    assert_eq!(k.expose_secret()[31], 0x00);
}

#[test]
fn refuses_wrong_length_and_non_hex() {
    assert_eq!(
        LinkKey::from_hex("abcd").unwrap_err(),
        KeyError::HexLength { got: 4 }
    );
    assert_eq!(
        LinkKey::from_hex(&HEX.replacen('9', "g", 1)).unwrap_err(),
        KeyError::HexDigit { position: 18 }
    );
    assert_eq!(
        LinkKey::from_bytes(&[1u8; 31]).unwrap_err(),
        KeyError::ByteLength { got: 31 }
    );
    assert_eq!(
        LinkKey::from_bytes(&[7u8; 32]).unwrap().expose_secret(),
        &[7u8; 32]
    );
    assert!(
        KeyError::HexLength { got: 4 }
            .to_string()
            .contains("64 hex digits")
    );
}

#[test]
fn debug_does_not_print_the_key() {
    let k = LinkKey::new([0xAB; 32]);
    let s = format!("{k:?} {k:#?}");
    assert!(!s.to_lowercase().contains("ab"), "{s}");
    assert!(!s.contains("171"), "{s}");
    assert!(s.contains("redacted"));
}

/// Asserts that a key's `Debug` names its type and shows no key material
/// (`key` holds only 0xAB bytes).
fn assert_redacted(debug: &str, type_name: &str) {
    assert!(debug.starts_with(type_name), "{debug}");
    assert!(
        !debug.to_lowercase().contains("ab") && !debug.contains("171"),
        "{debug}"
    );
}

#[test]
fn debug_of_every_derived_key_is_redacted() {
    let k = LinkKey::new([0xAB; 32]);
    assert_redacted(&format!("{:?}", k.handshake_key()), "MacKey(<redacted>)");
    let (agent, base) = (AgentId(1), AgentId::BASE);
    let bytes = k.session_key_bytes(agent, base, &[1; 16], &[2; 16]);
    let id = bytes.id;
    let shown = format!("{bytes:?}");
    assert_redacted(&shown, "SessionKeyBytes");
    assert!(
        shown.contains(&id.to_string()),
        "the key id is shown: {shown}"
    );
    assert_redacted(
        &format!("{:?}", bytes.rx(Role::Initiator)),
        "AeadKey(<redacted>)",
    );
    let secrets = bytes.secrets();
    assert_redacted(&format!("{secrets:?}"), "SessionSecrets");
    let keys = SessionKeys::for_role(secrets, Role::Responder);
    assert_redacted(&format!("{keys:?}"), "SessionKeys");
}

/// The bytes `value` occupied, read back after its destructor ran in place.
fn bytes_left_after_drop<T>(value: T) -> Vec<u8> {
    let mut slot = MaybeUninit::new(value);
    // SAFETY: `slot` holds an initialised `T`, dropped exactly once here; its
    // memory stays ours and is only read as plain bytes afterwards (the key
    // types are byte arrays and a u32, without padding).
    unsafe {
        slot.assume_init_drop();
        std::slice::from_raw_parts(slot.as_ptr().cast::<u8>(), size_of::<T>()).to_vec()
    }
}

#[test]
fn key_bytes_are_zeroized_on_drop() {
    let left = bytes_left_after_drop(LinkKey::new([0xAB; 32]));
    assert_eq!(left, [0u8; 32]);
    // A pending session's key bytes: only the 4-byte key id may remain.
    let k = LinkKey::new([0xAB; 32]);
    let bytes = k.session_key_bytes(AgentId(1), AgentId::BASE, &[1; 16], &[2; 16]);
    let id = bytes.id.to_le_bytes();
    let left = bytes_left_after_drop(bytes);
    assert_eq!(left.len(), 68);
    let nonzero = left.iter().filter(|b| **b != 0).count();
    assert!(nonzero <= id.len(), "{left:?}");
}
