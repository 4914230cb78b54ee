//! The hand-written `schema::SCHEMA` must describe the message types exactly:
//! this test regenerates the description from the types' own serde
//! `Deserialize` impls (struct and field names in wire order, primitive types,
//! options, sequences, every enum's variant list) and compares. Any change to
//! `msg.rs`, `ids.rs` or `geo.rs` that changes the wire format fails here until
//! `SCHEMA` (and so `SCHEMA_HASH`) is updated. Also: the handshake check.

use serde::de::value::{Error, U32Deserializer};
use serde::de::{self, DeserializeOwned, DeserializeSeed, Visitor};
use shared_msgs::limits::{MAX_OBSERVATIONS, MAX_PATH_NODES, MAX_SENSE_PER_NODE};
use shared_msgs::schema::{self, HandshakeError, SCHEMA, SCHEMA_HASH};
use shared_msgs::*;

/// A deserializer that produces a default value while writing down the shape it was asked for.
struct Rec<'a>(&'a mut String);

impl Rec<'_> {
    fn reborrow(&mut self) -> Rec<'_> {
        Rec(&mut *self.0)
    }
}

macro_rules! primitive {
    ($($method:ident => $visit:ident($($value:expr)?), $name:literal;)*) => {
        $(fn $method<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
            self.0.push_str($name);
            v.$visit($($value)?)
        })*
    };
}

impl<'de> de::Deserializer<'de> for Rec<'_> {
    type Error = Error;

    primitive! {
        deserialize_bool => visit_bool(false), "bool";
        deserialize_i8 => visit_i8(0), "i8";
        deserialize_i16 => visit_i16(0), "i16";
        deserialize_i32 => visit_i32(0), "i32";
        deserialize_i64 => visit_i64(0), "i64";
        deserialize_u8 => visit_u8(0), "u8";
        deserialize_u16 => visit_u16(0), "u16";
        deserialize_u32 => visit_u32(0), "u32";
        deserialize_u64 => visit_u64(0), "u64";
        deserialize_f32 => visit_f32(0.0), "f32";
        deserialize_f64 => visit_f64(0.0), "f64";
        deserialize_char => visit_char('0'), "char";
        deserialize_str => visit_str(""), "str";
        deserialize_string => visit_str(""), "str";
        deserialize_bytes => visit_bytes(&[]), "bytes";
        deserialize_byte_buf => visit_bytes(&[]), "bytes";
        deserialize_unit => visit_unit(), "()";
    }

    fn deserialize_option<V: Visitor<'de>>(mut self, v: V) -> Result<V::Value, Error> {
        self.0.push_str("Option<");
        let value = v.visit_some(self.reborrow())?;
        self.0.push('>');
        Ok(value)
    }
    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        v: V,
    ) -> Result<V::Value, Error> {
        self.0.push_str(name);
        v.visit_unit()
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        v: V,
    ) -> Result<V::Value, Error> {
        self.0.push_str(name);
        self.0.push('(');
        let value = v.visit_newtype_struct(self.reborrow())?;
        self.0.push(')');
        Ok(value)
    }
    fn deserialize_seq<V: Visitor<'de>>(mut self, v: V) -> Result<V::Value, Error> {
        self.0.push('[');
        let value = v.visit_seq(Elements {
            rec: self.reborrow(),
            fields: &[],
            left: 1,
            index: 0,
        })?;
        self.0.push(']');
        Ok(value)
    }
    fn deserialize_tuple<V: Visitor<'de>>(mut self, len: usize, v: V) -> Result<V::Value, Error> {
        self.0.push('(');
        let value = v.visit_seq(Elements {
            rec: self.reborrow(),
            fields: &[],
            left: len,
            index: 0,
        })?;
        self.0.push(')');
        Ok(value)
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        len: usize,
        v: V,
    ) -> Result<V::Value, Error> {
        self.0.push_str(name);
        self.reborrow().deserialize_tuple(len, v)
    }
    fn deserialize_struct<V: Visitor<'de>>(
        mut self,
        name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Error> {
        self.0.push_str(name);
        self.0.push('{');
        let value = v.visit_seq(Elements {
            rec: self.reborrow(),
            fields,
            left: fields.len(),
            index: 0,
        })?;
        self.0.push('}');
        Ok(value)
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Error> {
        self.0.push_str(name);
        self.0.push('[');
        self.0.push_str(&variants.join("|"));
        self.0.push(']');
        v.visit_enum(FirstUnitVariant)
    }
    fn deserialize_map<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Error> {
        Err(de::Error::custom("maps are not part of the wire schema"))
    }
    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Error> {
        Err(de::Error::custom(
            "self-describing types are not part of the wire schema",
        ))
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Error> {
        Err(de::Error::custom(
            "identifiers are not part of the wire schema",
        ))
    }
    fn deserialize_ignored_any<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Error> {
        Err(de::Error::custom(
            "ignored values are not part of the wire schema",
        ))
    }
    fn is_human_readable(&self) -> bool {
        false
    }
}

/// Struct fields, tuple elements, or the one sample element of a sequence.
struct Elements<'a> {
    rec: Rec<'a>,
    fields: &'static [&'static str],
    left: usize,
    index: usize,
}

impl<'de> de::SeqAccess<'de> for Elements<'_> {
    type Error = Error;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, Error> {
        if self.left == 0 {
            return Ok(None);
        }
        if self.index > 0 {
            self.rec.0.push(',');
        }
        if let Some(name) = self.fields.get(self.index) {
            self.rec.0.push_str(name);
            self.rec.0.push(':');
        }
        self.left -= 1;
        self.index += 1;
        seed.deserialize(self.rec.reborrow()).map(Some)
    }
}

/// Every enum on the wire is unit-only; decode it as its first variant.
struct FirstUnitVariant;

impl<'de> de::EnumAccess<'de> for FirstUnitVariant {
    type Error = Error;
    type Variant = Self;
    fn variant_seed<V: DeserializeSeed<'de>>(self, seed: V) -> Result<(V::Value, Self), Error> {
        Ok((seed.deserialize(U32Deserializer::<Error>::new(0))?, self))
    }
}

impl<'de> de::VariantAccess<'de> for FirstUnitVariant {
    type Error = Error;
    fn unit_variant(self) -> Result<(), Error> {
        Ok(())
    }
    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, _: T) -> Result<T::Value, Error> {
        Err(de::Error::custom(
            "data-carrying enum: extend the schema recorder",
        ))
    }
    fn tuple_variant<V: Visitor<'de>>(self, _: usize, _: V) -> Result<V::Value, Error> {
        Err(de::Error::custom(
            "data-carrying enum: extend the schema recorder",
        ))
    }
    fn struct_variant<V: Visitor<'de>>(
        self,
        _: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Error> {
        Err(de::Error::custom(
            "data-carrying enum: extend the schema recorder",
        ))
    }
}

fn shape<T: DeserializeOwned>() -> String {
    let mut s = String::new();
    T::deserialize(Rec(&mut s)).expect("type is describable");
    s
}

/// The schema text as the types define it today.
fn generated_schema() -> String {
    let mut parts: Vec<String> = MessageTag::ALL
        .iter()
        .map(|&tag| {
            let body = match tag {
                MessageTag::Hello => shape::<Hello>(),
                MessageTag::Welcome => shape::<Welcome>(),
                MessageTag::Ack => shape::<Ack>(),
                MessageTag::Heartbeat => shape::<Heartbeat>(),
                MessageTag::HandshakeInit => shape::<HandshakeInit>(),
                MessageTag::HandshakeResponse => shape::<HandshakeResponse>(),
                MessageTag::HandshakeRequest => shape::<HandshakeRequest>(),
                MessageTag::Telemetry => shape::<Telemetry>(),
                MessageTag::MacroAction => shape::<MacroAction>(),
                MessageTag::Interrupt => shape::<Interrupt>(),
                MessageTag::MacroResult => shape::<MacroResult>(),
                MessageTag::Control => shape::<Control>(),
            };
            let class = match tag.class() {
                TrafficClass::Reliable => "reliable",
                TrafficClass::Telemetry => "telemetry",
            };
            format!("{:#06x} {class} {body}", tag as u16)
        })
        .collect();
    parts.push(format!(
        "limits MAX_PATH_NODES={MAX_PATH_NODES},MAX_SENSE_PER_NODE={MAX_SENSE_PER_NODE},MAX_OBSERVATIONS={MAX_OBSERVATIONS}"
    ));
    parts.join(";\n")
}

#[test]
fn hand_written_schema_matches_the_types() {
    let generated = generated_schema();
    assert!(
        generated == SCHEMA,
        "msg.rs changed the wire schema: set schema::SCHEMA to\n{generated}\n(current:\n{SCHEMA})"
    );
}

#[test]
fn recorder_sees_field_order_types_and_variants() {
    // The recorder itself must notice the kinds of change the schema test relies on.
    assert_eq!(shape::<GeoPoint>(), "GeoPoint{lat_e7:i32,lon_e7:i32}");
    assert_eq!(
        shape::<Control>(),
        "Control{kind:ControlKind[Stop|Resume|Abort]}"
    );
    assert_eq!(shape::<Option<EdgeId>>(), "Option<EdgeId(u16)>");
    assert!(shape::<MacroAction>().contains("path:[PathNode{node:NodeId(u16),"));
}

/// Independent FNV-1a reference.
fn fnv1a(bytes: &[u8]) -> u32 {
    bytes.iter().fold(0x811c_9dc5u32, |h, b| {
        (h ^ u32::from(*b)).wrapping_mul(0x0100_0193)
    })
}

#[test]
fn schema_hash_is_fnv1a_of_the_schema_text() {
    assert_eq!(schema::fnv1a32(b""), 0x811c_9dc5);
    assert_eq!(schema::fnv1a32(b"a"), 0xe40c_292c);
    assert_eq!(schema::fnv1a32(b"foobar"), 0xbf9c_f968);
    assert_eq!(SCHEMA_HASH, fnv1a(SCHEMA.as_bytes()));
    assert_ne!(
        SCHEMA_HASH,
        fnv1a(generated_schema().replace("u32", "u16").as_bytes())
    );
}

fn hello(protocol_version: u16, schema_hash: u32) -> Hello {
    Hello {
        protocol_version,
        schema_hash,
        agent: AgentId(1),
        vehicle: VehicleClass::Scout,
        boot: 1,
        state: None,
    }
}

#[test]
fn check_hello_refuses_version_and_schema_mismatch_clearly() {
    assert_eq!(
        schema::check_hello(&hello(PROTOCOL_VERSION, SCHEMA_HASH)),
        Ok(())
    );
    let v = schema::check_hello(&hello(PROTOCOL_VERSION + 1, SCHEMA_HASH)).unwrap_err();
    assert_eq!(
        v,
        HandshakeError::Version {
            ours: PROTOCOL_VERSION,
            theirs: PROTOCOL_VERSION + 1
        }
    );
    let text = v.to_string();
    assert!(
        text.contains(&format!("v{}", PROTOCOL_VERSION + 1))
            && text.contains(&format!("v{PROTOCOL_VERSION}")),
        "{text}"
    );
    let s = schema::check_hello(&hello(PROTOCOL_VERSION, SCHEMA_HASH ^ 1)).unwrap_err();
    let text = s.to_string();
    assert!(
        text.contains(&format!("{:#010x}", SCHEMA_HASH ^ 1))
            && text.contains(&format!("{SCHEMA_HASH:#010x}")),
        "{text}"
    );
    let w = Welcome {
        protocol_version: PROTOCOL_VERSION,
        schema_hash: 0,
        epoch: Epoch(0),
        result_accepted: None,
    };
    assert!(matches!(
        schema::check_welcome(&w),
        Err(HandshakeError::Schema { theirs: 0, .. })
    ));
}
