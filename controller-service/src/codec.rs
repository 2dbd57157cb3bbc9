//! Payloads of the protocol (docs/protocol.md): joint states in, commands out, in two encodings.
//!
//! * JSON (`application/json`, also `text/json` and the default `zenoh/bytes`): readable, for tools.
//! * zenoh-ext serialization (`zenoh/serialized`): compact, the hot path; the tuple layouts are
//!   [`STATE_TUPLE`], [`REFERENCE_TUPLE`] and [`WRENCH_TUPLE`]; the command's is generated from the
//!   runtime's declared outputs ([`crate::command::tuple`]).
//!
//! Every decoding error names the payload field. Sizes are bounded before anything is allocated:
//! a payload of at most [`MAX_PAYLOAD`] bytes, at most [`MAX_JOINTS`] joints, names of at most
//! [`MAX_NAME`] bytes.

use crate::zext::{Reader, Writer};
use serde::{Deserialize, Serialize};
use zenoh::bytes::Encoding;

/// Largest accepted payload (bytes).
pub const MAX_PAYLOAD: usize = 64 * 1024;
/// Most joints in a message.
pub const MAX_JOINTS: usize = 64;
/// Longest joint name (bytes).
pub const MAX_NAME: usize = 256;

/// The zenoh-ext layout of a state, as a Python type for `zenoh.ext.z_serialize`.
pub const STATE_TUPLE: &str =
    "(Int64 stamp_ns, UInt64 seq, list[str] name, list[float] position, list[float] velocity, list[float] wrench)";
/// The zenoh-ext layout of a target pose on `.../reference` (`twist`, `acceleration` empty when
/// absent), as a Python type for `zenoh.ext.z_serialize`.
pub const REFERENCE_TUPLE: &str =
    "(Int64 stamp_ns, list[float] position, list[float] quaternion, list[float] twist, list[float] acceleration)";
/// The zenoh-ext layout of a measured wrench on `.../wrench` (`moment` empty when absent).
pub const WRENCH_TUPLE: &str = "(Int64 stamp_ns, list[float] force, list[float] moment)";

/// Longest number list of a reference or wrench message (the checks then name the exact size).
const MAX_SMALL_LIST: usize = 16;

/// Which of the two encodings a payload uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// JSON text.
    Json,
    /// zenoh-ext serialization.
    ZenohExt,
}

impl Format {
    /// The format of a sample or query with this encoding, or an error naming it.
    pub fn of(encoding: Option<&Encoding>) -> Result<Format, FieldError> {
        let Some(e) = encoding else { return Ok(Format::Json) };
        if *e == Encoding::ZENOH_SERIALIZED {
            Ok(Format::ZenohExt)
        } else if *e == Encoding::APPLICATION_JSON || *e == Encoding::TEXT_JSON || *e == Encoding::ZENOH_BYTES || *e == Encoding::TEXT_PLAIN
        {
            Ok(Format::Json)
        } else {
            // The same with parameters (`application/json;charset=utf-8`): the media type decides.
            // Only here, off the usual path, is the encoding turned into text.
            let text = e.to_string();
            let (media, parameters) = text.split_once(';').unwrap_or((text.as_str(), ""));
            let utf8 = parameters.split(';').all(|p| {
                let p = p.trim().to_ascii_lowercase();
                p.is_empty() || !p.starts_with("charset=") || p == "charset=utf-8" || p == "charset=\"utf-8\""
            });
            match media.trim().to_ascii_lowercase().as_str() {
                "application/json" | "text/json" | "text/plain" if utf8 => Ok(Format::Json),
                "zenoh/serialized" => Ok(Format::ZenohExt),
                _ => Err(FieldError::new(
                    "encoding",
                    format!(
                        "unsupported encoding '{}'; use application/json (UTF-8) or zenoh/serialized",
                        brace_control::limits::excerpt(&text, 80)
                    ),
                )),
            }
        }
    }

    /// The Zenoh encoding to reply with.
    pub fn encoding(self) -> Encoding {
        match self {
            Format::Json => Encoding::APPLICATION_JSON,
            Format::ZenohExt => Encoding::ZENOH_SERIALIZED,
        }
    }
}

/// A refused input: which field and why.
#[derive(Clone, Debug, PartialEq, Serialize, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// The payload field (`position[3]`, `name[1]`, `stamp_ns`, ...), `payload` or `encoding`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl FieldError {
    /// An error on `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }
}

impl From<crate::zext::ReadError> for FieldError {
    fn from(e: crate::zext::ReadError) -> Self {
        FieldError { field: e.field, message: e.problem }
    }
}

/// A joint state, shaped like ROS 2 `sensor_msgs/JointState` (physical joints only).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointState {
    /// Measurement time (integer nanoseconds, any origin).
    pub stamp_ns: i64,
    /// Sequence number, echoed in the command.
    pub seq: u64,
    /// Joint names (URDF).
    pub name: Vec<String>,
    /// Joint positions (rad or m), in `name` order.
    pub position: Vec<f64>,
    /// Joint velocities (rad/s or m/s), in `name` order.
    pub velocity: Vec<f64>,
    /// Measured wrench `[fx, fy, fz, mx, my, mz]` (N, N m) in the scenario's wrench axes; optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wrench: Option<Vec<f64>>,
}

/// Pulls the field name out of a serde_json message (`missing field `seq``, `unknown field `x``).
fn serde_field(message: &str) -> String {
    let mut parts = message.split('`');
    // A name the sender made up (empty, a backtick in it, odd characters) is not a field of
    // ours: the payload is named instead (the message quotes it).
    let ours = |name: &str| !name.is_empty() && name.len() <= 64 && name.chars().all(|c| c.is_ascii_alphanumeric() || "_.".contains(c));
    // An unknown field is quoted whole, backticks and all, up to the list of the expected ones.
    if let Some(rest) = message.strip_prefix("unknown field `") {
        let name = rest.rfind("`, expected").map_or(rest, |end| &rest[..end]);
        return if ours(name) { name.to_string() } else { "payload".to_string() };
    }
    match (parts.next(), parts.next()) {
        (Some(before), Some(name)) if before.contains("field") && ours(name) => name.to_string(),
        _ => "payload".to_string(),
    }
}

/// Parses JSON into `T`, naming the field on failure.
pub fn from_json<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, FieldError> {
    check_size(bytes)?;
    serde_json::from_slice(bytes).map_err(|e| {
        let message = e.to_string();
        FieldError::new(serde_field(&message), message)
    })
}

fn check_size(bytes: &[u8]) -> Result<(), FieldError> {
    if bytes.len() > MAX_PAYLOAD {
        return Err(FieldError::new("payload", format!("{} bytes; at most {MAX_PAYLOAD}", bytes.len())));
    }
    if bytes.is_empty() {
        return Err(FieldError::new("payload", "empty payload"));
    }
    Ok(())
}

impl JointState {
    /// Decodes a state into `self` (buffers reused).
    pub fn decode_into(&mut self, format: Format, bytes: &[u8]) -> Result<(), FieldError> {
        match format {
            Format::Json => {
                *self = from_json(bytes)?;
            }
            Format::ZenohExt => {
                check_size(bytes)?;
                let mut r = Reader::new(bytes);
                self.stamp_ns = r.i64("stamp_ns")?;
                self.seq = r.u64("seq")?;
                let n = r.len("name", MAX_JOINTS)?;
                self.name.truncate(n);
                for i in 0..n {
                    let s = r.str_at("name", i, MAX_NAME)?;
                    if i < self.name.len() {
                        if self.name[i] != s {
                            self.name[i].clear();
                            self.name[i].push_str(s);
                        }
                    } else {
                        self.name.push(s.to_string());
                    }
                }
                r.f64s_into("position", MAX_JOINTS, &mut self.position)?;
                r.f64s_into("velocity", MAX_JOINTS, &mut self.velocity)?;
                let mut w = self.wrench.take().unwrap_or_default();
                r.f64s_into("wrench", 6, &mut w)?;
                self.wrench = if w.is_empty() { None } else { Some(w) };
                r.finish()?;
            }
        }
        self.check_shape()
    }

    /// The `seq` of a state payload that could not be decoded, when it can be read at all: the
    /// JSON object's `seq` field (parsed alone, the rest ignored), or zenoh-ext's second field
    /// (bytes 8-16). For error replies, so that a refusal still names the state it refuses.
    pub fn seq_of(format: Format, bytes: &[u8]) -> Option<u64> {
        match format {
            Format::Json => {
                #[derive(Deserialize)]
                struct Seq {
                    seq: u64,
                }
                if bytes.len() > MAX_PAYLOAD {
                    return None;
                }
                serde_json::from_slice::<Seq>(bytes).ok().map(|s| s.seq)
            }
            Format::ZenohExt => bytes.get(8..16).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes"))),
        }
    }

    /// Sizes and finiteness (joint names are matched later, against the robot).
    pub fn check_shape(&self) -> Result<(), FieldError> {
        let n = self.name.len();
        if n > MAX_JOINTS {
            return Err(FieldError::new("name", format!("{n} joints; at most {MAX_JOINTS}")));
        }
        if let Some((i, s)) = self.name.iter().enumerate().find(|(_, s)| s.len() > MAX_NAME) {
            return Err(FieldError::new(format!("name[{i}]"), format!("{} bytes; at most {MAX_NAME}", s.len())));
        }
        for (field, values) in [("position", &self.position), ("velocity", &self.velocity)] {
            if values.len() != n {
                return Err(FieldError::new(field, format!("{} values for {n} names", values.len())));
            }
            if let Some((i, v)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(FieldError::new(format!("{field}[{i}]"), format!("not finite: {v} (joint {})", self.name[i])));
            }
        }
        if let Some(w) = &self.wrench {
            if w.len() != 6 {
                return Err(FieldError::new("wrench", format!("{} values; expected 6 [fx, fy, fz, mx, my, mz] (N, N m)", w.len())));
            }
            if let Some((i, v)) = w.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(FieldError::new(format!("wrench[{i}]"), format!("not finite: {v}")));
            }
        }
        Ok(())
    }

    /// Encodes (for clients and tests).
    pub fn encode(&self, format: Format) -> Vec<u8> {
        match format {
            Format::Json => serde_json::to_vec(self).expect("a state serialises"),
            Format::ZenohExt => {
                let mut w = Writer::new();
                w.i64(self.stamp_ns);
                w.u64(self.seq);
                w.strs(&self.name);
                w.f64s(&self.position);
                w.f64s(&self.velocity);
                w.f64s(self.wrench.as_deref().unwrap_or(&[]));
                w.bytes
            }
        }
    }
}

/// The longest session id an attachment carries (a Zenoh id is at most 32 hex digits).
pub const MAX_SOURCE_LEN: usize = 32;

/// The attachment on every command, reply and status: `(UInt64 seq, Int64 stamp_ns, String
/// source)` in zenoh-ext serialization: the state's sequence number and stamp (for a status the
/// last accepted ones, and the wall-clock time of the status for `stamp_ns`), and the id of the
/// service's Zenoh session (`session_id` in the config reply). A plant that accepts only
/// commands whose source is its service's ignores other publishers' on the same key (a second
/// service, a test tool). It does not stop a peer that copies the id: the hardened config's
/// access control does.
/// Fixed-size: on the stack, no `Vec`.
#[derive(Clone, Copy, Debug)]
pub struct Attachment {
    bytes: [u8; 17 + MAX_SOURCE_LEN],
    len: usize,
}

impl Attachment {
    /// The serialized bytes.
    pub fn as_slice(&self) -> &[u8] {
        &self.bytes[..self.len]
    }
}

/// The attachment of `seq`, `stamp_ns` and `source` (cut to [`MAX_SOURCE_LEN`] bytes at a
/// character boundary; a Zenoh id is ASCII).
pub fn attachment(seq: u64, stamp_ns: i64, source: &str) -> Attachment {
    let mut end = source.len().min(MAX_SOURCE_LEN);
    while !source.is_char_boundary(end) {
        end -= 1;
    }
    let source = &source.as_bytes()[..end];
    let mut bytes = [0u8; 17 + MAX_SOURCE_LEN];
    bytes[..8].copy_from_slice(&seq.to_le_bytes());
    bytes[8..16].copy_from_slice(&stamp_ns.to_le_bytes());
    // A length below 128 is one LEB128 byte.
    bytes[16] = source.len() as u8;
    bytes[17..17 + source.len()].copy_from_slice(source);
    Attachment { bytes, len: 17 + source.len() }
}

/// Reads an attachment written by [`attachment`]: seq, stamp and source.
pub fn read_attachment(bytes: &[u8]) -> Result<(u64, i64, String), FieldError> {
    let mut r = Reader::new(bytes);
    let seq = r.u64("attachment.seq")?;
    let stamp = r.i64("attachment.stamp_ns")?;
    let source = r.str("attachment.source", MAX_SOURCE_LEN)?.to_string();
    r.finish()?;
    Ok((seq, stamp, source))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ConfigChange {
    #[serde(deserialize_with = "unique_entries")]
    set: std::collections::BTreeMap<String, f64>,
}

/// A JSON object whose keys are all different: `{"kp.x": -1, "kp.x": 450}` is refused, not
/// read as its last value (a check of -1 would never run), as a state's fields are.
fn unique_entries<'de, D: serde::Deserializer<'de>>(d: D) -> Result<std::collections::BTreeMap<String, f64>, D::Error> {
    struct Entries;
    impl<'de> serde::de::Visitor<'de> for Entries {
        type Value = std::collections::BTreeMap<String, f64>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of tunable names and numbers")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut out = std::collections::BTreeMap::new();
            while let Some((key, value)) = map.next_entry::<String, f64>()? {
                if out.contains_key(&key) {
                    return Err(serde::de::Error::custom(format!(
                        "field `set.{}` is given twice",
                        brace_control::limits::excerpt(&key, 80)
                    )));
                }
                out.insert(key, value);
            }
            Ok(out)
        }
    }
    d.deserialize_map(Entries)
}

/// The tunables a `config` query's JSON payload `{"set": {"kp.x": 350.0, ...}}` asks for, in
/// name order; refuses other fields, repeated names, non-numbers and payloads over the size bound.
/// Their bounds are checked where they are applied ([`crate::engine::Engine::set_tunables`]).
pub fn config_change(bytes: &[u8]) -> Result<Vec<(String, f64)>, FieldError> {
    let change: ConfigChange = from_json(bytes)?;
    Ok(change.set.into_iter().collect())
}

/// A target pose on `.../reference`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceMsg {
    /// Time of the target (ns); must increase.
    pub stamp_ns: i64,
    /// Position of the task point (m, base frame).
    pub position: Vec<f64>,
    /// Orientation as a unit quaternion `[w, x, y, z]` (base frame).
    pub quaternion: Vec<f64>,
    /// Desired twist `[vx, vy, vz, wx, wy, wz]` (m/s, rad/s, base axes); zero when absent.
    #[serde(default)]
    pub twist: Option<Vec<f64>>,
    /// Desired acceleration (m/s^2, rad/s^2); zero when absent.
    #[serde(default)]
    pub acceleration: Option<Vec<f64>>,
}

/// A measured wrench on `.../wrench`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchMsg {
    /// Time of the measurement (ns); must increase.
    pub stamp_ns: i64,
    /// Force (N), in the scenario's wrench axes.
    pub force: Vec<f64>,
    /// Moment (N m); zero when absent.
    #[serde(default)]
    pub moment: Option<Vec<f64>>,
}

/// `N` finite numbers from `values`, or an error naming `field`.
pub fn fixed<const N: usize>(field: &str, values: &[f64], form: &str) -> Result<[f64; N], FieldError> {
    let array: [f64; N] = values.try_into().map_err(|_| FieldError::new(field, format!("{} values; expected {N} {form}", values.len())))?;
    if let Some((i, v)) = array.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(FieldError::new(format!("{field}[{i}]"), format!("not finite: {v}")));
    }
    Ok(array)
}

/// A checked target: position (m), unit quaternion `[w, x, y, z]`, twist, acceleration.
pub type CheckedReference = ([f64; 3], [f64; 4], [f64; 6], [f64; 6]);

impl ReferenceMsg {
    /// Checked position, unit quaternion, twist and acceleration.
    pub fn checked(&self) -> Result<CheckedReference, FieldError> {
        let p = fixed::<3>("position", &self.position, "[x, y, z] (m)")?;
        let q = fixed::<4>("quaternion", &self.quaternion, "[w, x, y, z]")?;
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(FieldError::new("quaternion", format!("norm {norm}; expected a unit quaternion (within 1e-6)")));
        }
        let t = match &self.twist {
            Some(v) => fixed::<6>("twist", v, "[vx, vy, vz, wx, wy, wz]")?,
            None => [0.0; 6],
        };
        let a = match &self.acceleration {
            Some(v) => fixed::<6>("acceleration", v, "[ax, ay, az, alphax, alphay, alphaz]")?,
            None => [0.0; 6],
        };
        Ok((p, q, t, a))
    }
}

/// An optional list in zenoh-ext form: empty means absent.
fn optional(values: Vec<f64>) -> Option<Vec<f64>> {
    (!values.is_empty()).then_some(values)
}

/// `(Int64 stamp_ns, list[float] ...)` in zenoh-ext form: the layout of [`REFERENCE_TUPLE`] and
/// [`WRENCH_TUPLE`].
fn encode_stamped(stamp_ns: i64, lists: &[&[f64]]) -> Vec<u8> {
    let mut w = Writer::new();
    w.i64(stamp_ns);
    for list in lists {
        w.f64s(list);
    }
    w.bytes
}

/// Reads what [`encode_stamped`] writes, each list named by `fields` in errors and at most
/// [`MAX_SMALL_LIST`] long.
fn decode_stamped<const N: usize>(bytes: &[u8], fields: [&str; N]) -> Result<(i64, [Vec<f64>; N]), FieldError> {
    check_size(bytes)?;
    let mut r = Reader::new(bytes);
    let stamp_ns = r.i64("stamp_ns")?;
    let mut lists: [Vec<f64>; N] = std::array::from_fn(|_| Vec::new());
    for (field, list) in fields.into_iter().zip(lists.iter_mut()) {
        r.f64s_into(field, MAX_SMALL_LIST, list)?;
    }
    r.finish()?;
    Ok((stamp_ns, lists))
}

impl ReferenceMsg {
    /// Decodes (JSON or [`REFERENCE_TUPLE`]); fields are checked by [`ReferenceMsg::checked`].
    pub fn decode(format: Format, bytes: &[u8]) -> Result<ReferenceMsg, FieldError> {
        match format {
            Format::Json => from_json(bytes),
            Format::ZenohExt => {
                let (stamp_ns, [position, quaternion, twist, acceleration]) =
                    decode_stamped(bytes, ["position", "quaternion", "twist", "acceleration"])?;
                Ok(ReferenceMsg { stamp_ns, position, quaternion, twist: optional(twist), acceleration: optional(acceleration) })
            }
        }
    }

    /// Encodes (for clients and tests).
    pub fn encode(&self, format: Format) -> Vec<u8> {
        match format {
            Format::Json => serde_json::to_vec(self).expect("a reference serialises"),
            Format::ZenohExt => encode_stamped(
                self.stamp_ns,
                &[&self.position, &self.quaternion, self.twist.as_deref().unwrap_or(&[]), self.acceleration.as_deref().unwrap_or(&[])],
            ),
        }
    }
}

impl WrenchMsg {
    /// Decodes (JSON or [`WRENCH_TUPLE`]); fields are checked by [`WrenchMsg::checked`].
    pub fn decode(format: Format, bytes: &[u8]) -> Result<WrenchMsg, FieldError> {
        match format {
            Format::Json => from_json(bytes),
            Format::ZenohExt => {
                let (stamp_ns, [force, moment]) = decode_stamped(bytes, ["force", "moment"])?;
                Ok(WrenchMsg { stamp_ns, force, moment: optional(moment) })
            }
        }
    }

    /// Encodes (for clients and tests).
    pub fn encode(&self, format: Format) -> Vec<u8> {
        match format {
            Format::Json => serde_json::to_vec(self).expect("a wrench serialises"),
            Format::ZenohExt => encode_stamped(self.stamp_ns, &[&self.force, self.moment.as_deref().unwrap_or(&[])]),
        }
    }

    /// Checked `[f; m]`.
    pub fn checked(&self) -> Result<[f64; 6], FieldError> {
        let f = fixed::<3>("force", &self.force, "[fx, fy, fz] (N)")?;
        let m = match &self.moment {
            Some(v) => fixed::<3>("moment", v, "[mx, my, mz] (N m)")?,
            None => [0.0; 3],
        };
        Ok([f[0], f[1], f[2], m[0], m[1], m[2]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use zenoh_ext::z_serialize;

    #[test]
    fn attachment_is_z_serialize_of_seq_stamp_and_source() {
        let id = "a1b2c3d4e5f60718293a4b5c6d7e8f90";
        let a = attachment(7, -3, id);
        assert_eq!(z_serialize(&(7u64, -3i64, id.to_string())).to_bytes().as_ref(), a.as_slice());
        assert_eq!(read_attachment(a.as_slice()).unwrap(), (7, -3, id.to_string()));
        // Longer sources are cut to the bound, at a character boundary.
        let long = "é".repeat(40);
        let (_, _, cut) = read_attachment(attachment(1, 2, &long).as_slice()).unwrap();
        assert_eq!(cut, "é".repeat(16));
        assert!(read_attachment(&a.as_slice()[..20]).is_err());
    }

    fn state() -> JointState {
        JointState {
            stamp_ns: 1_000_000,
            seq: 3,
            name: vec!["a".into(), "b".into()],
            position: vec![0.1, -0.2],
            velocity: vec![0.0, 1.5],
            wrench: None,
        }
    }

    #[test]
    fn state_round_trips_in_both_encodings_and_matches_z_serialize() {
        for format in [Format::Json, Format::ZenohExt] {
            let mut back = JointState::default();
            back.decode_into(format, &state().encode(format)).unwrap();
            assert_eq!(back, state());
        }
        let s = state();
        let z = z_serialize(&(s.stamp_ns, s.seq, s.name.clone(), s.position.clone(), s.velocity.clone(), Vec::<f64>::new()));
        assert_eq!(z.to_bytes().as_ref(), s.encode(Format::ZenohExt).as_slice());
    }

    #[test]
    fn bad_states_name_the_field() {
        let decode = |format, bytes: &[u8]| JointState::default().decode_into(format, bytes).unwrap_err();
        assert_eq!(decode(Format::Json, b"{\"stamp_ns\": 1, \"name\": [], \"position\": [], \"velocity\": []}").field, "seq");
        assert_eq!(
            decode(Format::Json, b"{\"stamp_ns\": 1, \"seq\": 1, \"name\": [], \"position\": [], \"velocity\": [], \"effort\": []}").field,
            "effort"
        );
        assert_eq!(decode(Format::Json, b"not json").field, "payload");
        assert_eq!(decode(Format::Json, b"").field, "payload");
        assert_eq!(decode(Format::Json, &vec![b' '; MAX_PAYLOAD + 1]).field, "payload");
        let mut s = state();
        s.position[1] = f64::NAN;
        assert_eq!(decode(Format::ZenohExt, &s.encode(Format::ZenohExt)).field, "position[1]");
        let mut s = state();
        s.velocity.pop();
        assert_eq!(decode(Format::Json, &s.encode(Format::Json)).field, "velocity");
        let mut s = state();
        s.wrench = Some(vec![1.0; 5]);
        assert_eq!(decode(Format::Json, &s.encode(Format::Json)).field, "wrench");
        let bytes = state().encode(Format::ZenohExt);
        assert_eq!(decode(Format::ZenohExt, &bytes[..bytes.len() - 1]).field, "wrench");
        assert_eq!(decode(Format::ZenohExt, &bytes[..bytes.len() - 3]).field, "velocity");
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(decode(Format::ZenohExt, &long).field, "payload");
        let mut s = state();
        s.name[0] = "x".repeat(MAX_NAME + 1);
        assert_eq!(decode(Format::ZenohExt, &s.encode(Format::ZenohExt)).field, "name[0]");
        assert_eq!(Format::of(Some(&Encoding::IMAGE_PNG)).unwrap_err().field, "encoding");
        assert_eq!(Format::of(Some(&Encoding::ZENOH_SERIALIZED)).unwrap(), Format::ZenohExt);
    }

    #[test]
    fn reference_and_wrench_in_both_encodings_match_z_serialize() {
        let r = ReferenceMsg {
            stamp_ns: 4,
            position: vec![0.5, -0.2, 0.1],
            quaternion: vec![0.5, 0.5, 0.5, 0.5],
            twist: Some(vec![0.1; 6]),
            acceleration: None,
        };
        let z = z_serialize(&(4i64, r.position.clone(), r.quaternion.clone(), vec![0.1f64; 6], Vec::<f64>::new()));
        assert_eq!(r.encode(Format::ZenohExt), z.to_bytes().as_ref());
        for format in [Format::Json, Format::ZenohExt] {
            assert_eq!(ReferenceMsg::decode(format, &r.encode(format)).unwrap(), r);
        }
        let w = WrenchMsg { stamp_ns: -2, force: vec![0.0, 0.0, 55.0], moment: None };
        let z = z_serialize(&(-2i64, vec![0.0f64, 0.0, 55.0], Vec::<f64>::new()));
        assert_eq!(w.encode(Format::ZenohExt), z.to_bytes().as_ref());
        let with_moment = WrenchMsg { moment: Some(vec![1.0, 2.0, 3.0]), ..w.clone() };
        for m in [&w, &with_moment] {
            for format in [Format::Json, Format::ZenohExt] {
                assert_eq!(&WrenchMsg::decode(format, &m.encode(format)).unwrap(), m);
            }
        }
        // Errors name the field: a truncated force, a trailing byte, a huge claimed length, sizes.
        let bytes = w.encode(Format::ZenohExt);
        assert_eq!(WrenchMsg::decode(Format::ZenohExt, &bytes[..bytes.len() - 5]).unwrap_err().field, "force");
        let mut long = bytes.clone();
        long.push(0);
        assert_eq!(WrenchMsg::decode(Format::ZenohExt, &long).unwrap_err().field, "payload");
        let mut huge = Writer::new();
        huge.i64(1);
        huge.len(1 << 30);
        assert_eq!(ReferenceMsg::decode(Format::ZenohExt, &huge.bytes).unwrap_err().field, "position");
        let short = WrenchMsg { force: vec![1.0, 2.0], ..w };
        let back = WrenchMsg::decode(Format::ZenohExt, &short.encode(Format::ZenohExt)).unwrap();
        assert_eq!(back.checked().unwrap_err().field, "force");
        assert_eq!(ReferenceMsg::decode(Format::ZenohExt, b"").unwrap_err().field, "payload");
    }

    #[test]
    fn reference_and_wrench_checks() {
        let r = ReferenceMsg { stamp_ns: 0, position: vec![0.0; 3], quaternion: vec![0.5, 0.5, 0.5, 0.5], twist: None, acceleration: None };
        assert!(r.checked().is_ok());
        let bad = ReferenceMsg { quaternion: vec![1.0, 1.0, 0.0, 0.0], ..r.clone() };
        assert_eq!(bad.checked().unwrap_err().field, "quaternion");
        let bad = ReferenceMsg { twist: Some(vec![0.0; 5]), ..r };
        assert_eq!(bad.checked().unwrap_err().field, "twist");
        let w = WrenchMsg { stamp_ns: 0, force: vec![0.0, f64::INFINITY, 0.0], moment: None };
        assert_eq!(w.checked().unwrap_err().field, "force[1]");
    }
}
