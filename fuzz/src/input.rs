//! A byte cursor the harnesses read structured choices from, and the writer
//! the seed generator uses to produce inputs in the same layout.
//!
//! Deliberately simpler than `arbitrary`: every field is a fixed-width
//! little-endian integer or a length-prefixed byte string, so seeds can be
//! written by hand (`examples/gen_seeds.rs`) and a hex dump of a crashing
//! input can be read. An exhausted input reads as zeros and empty strings.

/// Reads fields off the front of a fuzz input.
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    data: &'a [u8],
}

impl<'a> Input<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Input { data }
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Up to `n` bytes (fewer when the input runs out).
    pub fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, tail) = self.data.split_at(n.min(self.data.len()));
        self.data = tail;
        head
    }

    /// Everything left.
    pub fn rest(&mut self) -> &'a [u8] {
        self.take(self.data.len())
    }

    fn array<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        let got = self.take(N);
        out[..got.len()].copy_from_slice(got);
        out
    }

    pub fn u8(&mut self) -> u8 {
        self.array::<1>()[0]
    }

    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.array())
    }

    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.array())
    }

    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.array())
    }

    /// A byte string prefixed by a one-byte length.
    pub fn bytes8(&mut self) -> &'a [u8] {
        let n = self.u8();
        self.take(n.into())
    }

    /// A byte string prefixed by a two-byte length.
    pub fn bytes16(&mut self) -> &'a [u8] {
        let n = self.u16();
        self.take(n.into())
    }

    /// A (lossily decoded) string prefixed by a one-byte length.
    pub fn str8(&mut self) -> String {
        String::from_utf8_lossy(self.bytes8()).into_owned()
    }
}

/// Builds an input in the layout [`Input`] reads.
#[derive(Clone, Debug, Default)]
pub struct Seed(pub Vec<u8>);

impl Seed {
    pub fn new() -> Self {
        Seed::default()
    }
    pub fn u8(mut self, v: u8) -> Self {
        self.0.push(v);
        self
    }
    pub fn u16(mut self, v: u16) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn u32(mut self, v: u32) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn u64(mut self, v: u64) -> Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn raw(mut self, b: &[u8]) -> Self {
        self.0.extend_from_slice(b);
        self
    }
    /// `b` prefixed by its one-byte length (truncated to 255 bytes).
    pub fn bytes8(self, b: &[u8]) -> Self {
        let b = &b[..b.len().min(255)];
        self.u8(b.len() as u8).raw(b)
    }
    /// `b` prefixed by its two-byte length (truncated to 65535 bytes).
    pub fn bytes16(self, b: &[u8]) -> Self {
        let b = &b[..b.len().min(65_535)];
        self.u16(b.len() as u16).raw(b)
    }
}
