//! The zenoh-ext serialization format (Zenoh's serialization RFC, as `zenoh_ext::z_serialize`
//! writes it and the Python client's `zenoh.ext` reads it), read and written by hand so that
//! every length an outsider sends is bounded before anything is allocated.
//!
//! Layout: numbers little-endian at their natural width; a sequence (a `Vec`, a string's bytes) is
//! its length as an unsigned LEB128 varint followed by its elements; a tuple is its fields one after
//! another, with no header. `zenoh_ext::z_deserialize` would allocate whatever length a payload
//! claims (`Vec::with_capacity(len)`), so the service never calls it on input.

/// Why a zenoh-ext payload cannot be read. `field` names the tuple field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{field}: {problem}")]
pub struct ReadError {
    /// Field name (as in the JSON form of the same message).
    pub field: String,
    /// What is wrong.
    pub problem: String,
}

/// A bounded reader over a payload.
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// Reads from the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { bytes, pos: 0 }
    }

    fn error(field: &str, problem: impl Into<String>) -> ReadError {
        ReadError { field: field.to_string(), problem: problem.into() }
    }

    fn take(&mut self, field: &str, n: usize) -> Result<&'a [u8], ReadError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| Self::error(field, format!("payload ends at byte {} but {n} more bytes are needed", self.bytes.len())))?;
        let slice = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(slice)
    }

    /// A little-endian `i64`.
    pub fn i64(&mut self, field: &str) -> Result<i64, ReadError> {
        Ok(i64::from_le_bytes(self.take(field, 8)?.try_into().expect("8 bytes")))
    }

    /// A little-endian `u64`.
    pub fn u64(&mut self, field: &str) -> Result<u64, ReadError> {
        Ok(u64::from_le_bytes(self.take(field, 8)?.try_into().expect("8 bytes")))
    }

    /// A little-endian `f64`.
    pub fn f64(&mut self, field: &str) -> Result<f64, ReadError> {
        Ok(f64::from_le_bytes(self.take(field, 8)?.try_into().expect("8 bytes")))
    }

    /// A sequence length, at most `max`.
    pub fn len(&mut self, field: &str, max: usize) -> Result<usize, ReadError> {
        let mut value: u64 = 0;
        for i in 0..10 {
            let byte = self.take(field, 1)?[0];
            value |= u64::from(byte & 0x7f) << (7 * i);
            if byte & 0x80 == 0 {
                return match usize::try_from(value) {
                    Ok(n) if n <= max => Ok(n),
                    _ => Err(Self::error(field, format!("sequence of {value} elements; at most {max}"))),
                };
            }
        }
        Err(Self::error(field, "length varint longer than 10 bytes"))
    }

    /// A sequence of `f64` of at most `max` elements, appended to `out` (cleared first).
    pub fn f64s_into(&mut self, field: &str, max: usize, out: &mut Vec<f64>) -> Result<(), ReadError> {
        let n = self.len(field, max)?;
        let bytes = self.take(field, n * 8)?;
        out.clear();
        out.extend(bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))));
        Ok(())
    }

    /// A UTF-8 string of at most `max` bytes.
    pub fn str(&mut self, field: &str, max: usize) -> Result<&'a str, ReadError> {
        let n = self.len(field, max)?;
        let bytes = self.take(field, n)?;
        std::str::from_utf8(bytes).map_err(|e| Self::error(field, format!("not UTF-8: {e}")))
    }

    /// Element `index` of the string sequence `field`; errors name `field[index]` (the name is
    /// formatted only on error, so reading allocates nothing).
    pub fn str_at(&mut self, field: &str, index: usize, max: usize) -> Result<&'a str, ReadError> {
        let result = (|| {
            let n = self.len(field, max)?;
            let bytes = self.take(field, n)?;
            std::str::from_utf8(bytes).map_err(|e| Self::error(field, format!("not UTF-8: {e}")))
        })();
        result.map_err(|e| ReadError { field: format!("{field}[{index}]"), problem: e.problem })
    }

    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<(), ReadError> {
        if self.pos == self.bytes.len() {
            Ok(())
        } else {
            Err(Self::error("payload", format!("{} bytes left after the last field", self.bytes.len() - self.pos)))
        }
    }
}

/// A writer producing the same bytes as `zenoh_ext::z_serialize` of the equivalent tuple.
#[derive(Default)]
pub struct Writer {
    /// The bytes written.
    pub bytes: Vec<u8>,
}

impl Writer {
    /// An empty writer.
    pub fn new() -> Self {
        Self::default()
    }

    /// A sequence length.
    pub fn len(&mut self, mut n: usize) {
        loop {
            let byte = (n & 0x7f) as u8;
            n >>= 7;
            if n == 0 {
                self.bytes.push(byte);
                return;
            }
            self.bytes.push(byte | 0x80);
        }
    }

    /// An `i64`.
    pub fn i64(&mut self, v: i64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// An `f64`.
    pub fn f64(&mut self, v: f64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }

    /// A sequence of `f64`.
    pub fn f64s(&mut self, v: &[f64]) {
        self.len(v.len());
        for x in v {
            self.f64(*x);
        }
    }

    /// A string.
    pub fn str(&mut self, s: &str) {
        self.len(s.len());
        self.bytes.extend_from_slice(s.as_bytes());
    }

    /// A sequence of strings.
    pub fn strs<S: AsRef<str>>(&mut self, v: &[S]) {
        self.len(v.len());
        for s in v {
            self.str(s.as_ref());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh_ext::{z_deserialize, z_serialize};

    #[test]
    fn writer_matches_z_serialize() {
        let names = vec!["a".to_string(), "joint_with_a_long_name".repeat(8)];
        let values: Vec<f64> = (0..200).map(|i| i as f64 * 0.5 - 3.0).collect();
        let expected = z_serialize(&(-5i64, 7u64, names.clone(), values.clone(), 1.5f64));
        let mut w = Writer::new();
        w.i64(-5);
        w.u64(7);
        w.strs(&names);
        w.f64s(&values);
        w.f64(1.5);
        assert_eq!(w.bytes, expected.to_bytes().as_ref());
        let back: (i64, u64, Vec<String>, Vec<f64>, f64) = z_deserialize(&zenoh::bytes::ZBytes::from(w.bytes.clone())).unwrap();
        assert_eq!(back, (-5, 7, names.clone(), values.clone(), 1.5));

        let mut r = Reader::new(&w.bytes);
        assert_eq!(r.i64("stamp_ns").unwrap(), -5);
        assert_eq!(r.u64("seq").unwrap(), 7);
        let n = r.len("name", 64).unwrap();
        assert_eq!(n, 2);
        assert_eq!(r.str("name[0]", 256).unwrap(), "a");
        assert_eq!(r.str("name[1]", 256).unwrap(), names[1]);
        let mut v = Vec::new();
        r.f64s_into("position", 256, &mut v).unwrap();
        assert_eq!(v, values);
        assert_eq!(r.f64("h").unwrap(), 1.5);
        r.finish().unwrap();
    }

    #[test]
    fn bounds_and_truncation_name_the_field() {
        let mut w = Writer::new();
        w.len(1 << 40);
        let e = Reader::new(&w.bytes).len("position", 64).unwrap_err();
        assert_eq!(e.field, "position");
        assert!(e.problem.contains("at most 64"), "{e}");
        let e = Reader::new(&[1, 2, 3]).i64("stamp_ns").unwrap_err();
        assert_eq!(e.field, "stamp_ns");
        let mut w = Writer::new();
        w.len(3);
        w.f64(1.0);
        let e = Reader::new(&w.bytes).f64s_into("velocity", 64, &mut Vec::new()).unwrap_err();
        assert_eq!(e.field, "velocity");
        let e = Reader::new(&[0xff; 12]).len("name", 64).unwrap_err();
        assert!(e.problem.contains("10 bytes"), "{e}");
        let mut r = Reader::new(&[0u8; 9]);
        r.i64("stamp_ns").unwrap();
        assert_eq!(r.finish().unwrap_err().field, "payload");
    }
}
