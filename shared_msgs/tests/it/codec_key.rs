//! Link key parsing and its redacted `Debug`.

use shared_msgs::frame::{KeyError, LinkKey};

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
