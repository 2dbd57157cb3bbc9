//! CDR (OMG XCDR1, little endian), the payload of every ROS 2 message on rmw_zenoh, read and
//! written by hand for the two messages the service speaks: every length a sender claims is
//! bounded before it is used, and reading allocates nothing.
//!
//! Layout: a 4-byte encapsulation header (`00 01 00 00`: plain CDR, little endian; the last two
//! bytes are options), then the fields in declaration order, each primitive aligned to its own
//! size (a `float64` to 8) counted from the byte after the header. A string is a `uint32` length
//! that counts its terminating NUL, the bytes, the NUL; a sequence is a `uint32` count, then its
//! elements. Writers may pad the payload's end to a multiple of 4 or 8: up to 7 trailing bytes are
//! accepted.

use crate::codec::{FieldError, JointState, MAX_NAME, MAX_PAYLOAD};

/// The encapsulation header the service writes: plain CDR, little endian, no options.
pub const HEADER_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Most joints a JointState may name: a broadcaster publishes every joint of its robot (two arms,
/// a gripper, a mobile base), so more than one controller's.
pub const MAX_ROS_JOINTS: usize = 256;

/// Most trailing bytes after the last field (a writer's alignment padding).
pub const MAX_TRAILING: usize = 7;

/// A bounded CDR reader over one payload (header included).
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

fn error(field: &str, message: impl Into<String>) -> FieldError {
    FieldError::new(field, message)
}

impl<'a> Reader<'a> {
    /// Checks the size and the encapsulation header; reads from the first field on.
    pub fn new(bytes: &'a [u8]) -> Result<Reader<'a>, FieldError> {
        if bytes.len() > MAX_PAYLOAD {
            return Err(error("payload", format!("{} bytes; at most {MAX_PAYLOAD}", bytes.len())));
        }
        if bytes.len() < 4 {
            return Err(error("payload", format!("{} bytes: shorter than the 4-byte CDR encapsulation header", bytes.len())));
        }
        let problem = match [bytes[0], bytes[1]] {
            [0x00, 0x01] => None,
            [0x00, 0x00] => {
                Some("big-endian CDR (header 00 00): ROS 2 on rmw_zenoh writes little endian (00 01); only that is read".into())
            }
            [a, b] => Some(format!("CDR encapsulation {a:02x} {b:02x} is not plain little-endian CDR (00 01), as rmw_zenoh writes it")),
        };
        if let Some(p) = problem {
            return Err(error("payload", p));
        }
        Ok(Reader { bytes: &bytes[4..], pos: 0 })
    }

    fn align(&mut self, field: &str, to: usize) -> Result<(), FieldError> {
        let pad = (to - self.pos % to) % to;
        self.take(field, pad).map(|_| ())
    }

    fn take(&mut self, field: &str, n: usize) -> Result<&'a [u8], FieldError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            error(field, format!("truncated: the payload ends at byte {} but {n} more bytes are needed", self.bytes.len() + 4))
        })?;
        let slice = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(slice)
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &str) -> Result<u32, FieldError> {
        self.align(field, 4)?;
        Ok(u32::from_le_bytes(self.take(field, 4)?.try_into().expect("4 bytes")))
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &str) -> Result<i32, FieldError> {
        self.align(field, 4)?;
        Ok(i32::from_le_bytes(self.take(field, 4)?.try_into().expect("4 bytes")))
    }

    /// A sequence count, at most `max`.
    pub fn count(&mut self, field: &str, max: usize) -> Result<usize, FieldError> {
        let n = self.u32(field)? as usize;
        if n > max {
            return Err(error(field, format!("{n} elements; at most {max}")));
        }
        Ok(n)
    }

    /// A string of at most `max` bytes (its NUL not counted); the NUL must be there.
    pub fn str(&mut self, field: &str, max: usize) -> Result<&'a str, FieldError> {
        let (a, b) = self.str_span(field, max)?;
        Ok(std::str::from_utf8(&self.bytes[a..b]).expect("checked by str_span"))
    }

    /// As [`Reader::str`], the string's byte range in [`Reader::body`] (checked UTF-8).
    pub fn str_span(&mut self, field: &str, max: usize) -> Result<(usize, usize), FieldError> {
        let n = self.u32(field)? as usize;
        if n == 0 {
            // Not valid CDR (the length counts the NUL), but some writers send it for "".
            return Ok((self.pos, self.pos));
        }
        if n - 1 > max {
            return Err(error(field, format!("a string of {} bytes; at most {max}", n - 1)));
        }
        let start = self.pos;
        let bytes = self.take(field, n)?;
        let (text, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(error(field, "string without its terminating NUL"));
        }
        std::str::from_utf8(text).map_err(|e| error(field, format!("not UTF-8: {e}")))?;
        Ok((start, start + n - 1))
    }

    /// The payload after the encapsulation header (what [`Reader::str_span`] ranges index).
    pub fn body(&self) -> &'a [u8] {
        self.bytes
    }

    /// A sequence of `float64`: its count (at most `max`) and its bytes, to be read with [`f64_at`].
    pub fn f64s(&mut self, field: &str, max: usize) -> Result<&'a [u8], FieldError> {
        let n = self.count(field, max)?;
        if n > 0 {
            self.align(field, 8)?;
        }
        self.take(field, n * 8)
    }

    /// Fails if more than [`MAX_TRAILING`] bytes follow the last field.
    pub fn finish(&self) -> Result<(), FieldError> {
        let left = self.bytes.len() - self.pos;
        if left > MAX_TRAILING {
            return Err(error("payload", format!("{left} bytes after the last field (at most {MAX_TRAILING} of padding)")));
        }
        Ok(())
    }
}

/// Element `i` of a `float64` sequence's bytes.
pub fn f64_at(bytes: &[u8], i: usize) -> f64 {
    f64::from_le_bytes(bytes[8 * i..8 * i + 8].try_into().expect("8 bytes"))
}

/// A CDR writer (little endian) into a reused buffer.
pub struct Writer<'a> {
    out: &'a mut Vec<u8>,
}

impl<'a> Writer<'a> {
    /// Clears `out` and writes the header.
    pub fn new(out: &'a mut Vec<u8>) -> Writer<'a> {
        out.clear();
        out.extend_from_slice(&HEADER_LE);
        Writer { out }
    }

    fn align(&mut self, to: usize) {
        while (self.out.len() - 4) % to != 0 {
            self.out.push(0);
        }
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }

    /// A string (length with the NUL, bytes, NUL).
    pub fn str(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }

    /// A sequence of `float64`.
    pub fn f64s(&mut self, values: impl ExactSizeIterator<Item = f64>) {
        self.u32(values.len() as u32);
        if values.len() > 0 {
            self.align(8);
        }
        for v in values {
            self.out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// `builtin_interfaces/Time` as integer nanoseconds; `nanosec` must be below one second.
pub fn stamp_ns(sec: i32, nanosec: u32) -> Result<i64, FieldError> {
    if nanosec >= 1_000_000_000 {
        return Err(error("header.stamp.nanosec", format!("{nanosec}: must be below 1000000000")));
    }
    Ok(i64::from(sec) * 1_000_000_000 + i64::from(nanosec))
}

/// Reads `sensor_msgs/msg/JointState` payloads into a [`JointState`] of one controller's joints.
///
/// The message may name any superset of the joints, in any order (a `joint_state_broadcaster`
/// publishes every joint of the robot); each of ours must appear exactly once, with a finite
/// position and velocity. Efforts are read past (their length is not checked) and ignored.
/// Errors name the message's field and entry (`position[3]`) and the joint.
pub struct JointStatePicker {
    joints: Vec<String>,
    /// For each joint of ours, its index in the last message.
    index: Vec<usize>,
    /// The byte ranges of the last message's names (reused).
    names: Vec<(usize, usize)>,
}

impl JointStatePicker {
    /// A picker of `joints` (chain order: the order of the state it fills).
    pub fn new(joints: &[String]) -> JointStatePicker {
        JointStatePicker { joints: joints.to_vec(), index: vec![0; joints.len()], names: Vec::with_capacity(MAX_ROS_JOINTS) }
    }

    /// Where joint `k` of ours (chain order) was in the last message read: the entry an error
    /// about `position[k]` of the state must name in the message.
    pub fn message_index(&self, k: usize) -> Option<usize> {
        self.index.get(k).copied()
    }

    /// Decodes `bytes` into `state` (our joints in chain order, `stamp_ns` from the header, `seq`
    /// as given: the attachment's sequence number). Allocates nothing once `state` has its shape.
    pub fn decode_into(&mut self, bytes: &[u8], seq: u64, state: &mut JointState) -> Result<(), FieldError> {
        let mut r = Reader::new(bytes)?;
        let sec = r.i32("header.stamp.sec")?;
        let nanosec = r.u32("header.stamp.nanosec")?;
        let stamp = stamp_ns(sec, nanosec)?;
        r.str("header.frame_id", MAX_NAME)?;
        let n = r.count("name", MAX_ROS_JOINTS)?;
        self.names.clear();
        for i in 0..n {
            let span = r.str_span("name", MAX_NAME).map_err(|e| error(&format!("name[{i}]"), e.message))?;
            self.names.push(span);
        }
        let body = r.body();
        let (names, index) = (&self.names, &mut self.index);
        let name = |i: usize| -> &str {
            let (a, b) = names[i];
            std::str::from_utf8(&body[a..b]).expect("checked when read")
        };
        for (k, joint) in self.joints.iter().enumerate() {
            let mut found = None;
            for i in 0..n {
                if name(i) == joint {
                    if let Some(first) = found {
                        return Err(error(&format!("name[{i}]"), format!("joint '{joint}' appears twice (also name[{first}])")));
                    }
                    found = Some(i);
                }
            }
            index[k] = found.ok_or_else(|| {
                let list: Vec<&str> = (0..n.min(12)).map(name).collect();
                let more = if n > 12 { format!(" and {} more", n - 12) } else { String::new() };
                error("name", format!("joint '{joint}' is missing; the message names {n} joints: [{}]{more}", list.join(", ")))
            })?;
        }
        let position = r.f64s("position", MAX_ROS_JOINTS)?;
        let velocity = r.f64s("velocity", MAX_ROS_JOINTS)?;
        r.f64s("effort", MAX_ROS_JOINTS)?;
        r.finish()?;
        for (field, values) in [("position", position), ("velocity", velocity)] {
            let count = values.len() / 8;
            if count != n {
                let need = if field == "velocity" && count == 0 { " (the controller needs every joint's velocity)" } else { "" };
                return Err(error(field, format!("{count} values for {n} names{need}")));
            }
            for (k, &i) in self.index.iter().enumerate() {
                let v = f64_at(values, i);
                if !v.is_finite() {
                    return Err(error(&format!("{field}[{i}]"), format!("not finite: {v} (joint {})", self.joints[k])));
                }
            }
        }
        if state.name != self.joints {
            state.name.clone_from(&self.joints);
        }
        state.stamp_ns = stamp;
        state.seq = seq;
        state.position.clear();
        state.velocity.clear();
        state.position.extend(self.index.iter().map(|&i| f64_at(position, i)));
        state.velocity.extend(self.index.iter().map(|&i| f64_at(velocity, i)));
        state.wrench = None;
        Ok(())
    }
}

/// `sensor_msgs/msg/JointState` (for clients and tests).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosJointState {
    /// `header.stamp` (sec, nanosec).
    pub stamp: (i32, u32),
    /// `header.frame_id`.
    pub frame_id: String,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

impl RosJointState {
    /// The CDR payload.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let mut w = Writer::new(&mut out);
        w.i32(self.stamp.0);
        w.u32(self.stamp.1);
        w.str(&self.frame_id);
        w.u32(self.name.len() as u32);
        for n in &self.name {
            w.str(n);
        }
        w.f64s(self.position.iter().copied());
        w.f64s(self.velocity.iter().copied());
        w.f64s(self.effort.iter().copied());
        out
    }
}

/// The label of the one dimension of a command's layout.
pub const JOINTS_LABEL: &str = "joints";

/// Encodes `std_msgs/msg/Float64MultiArray` with `data` = `torques` and a layout of one
/// dimension labelled `joints`, size and stride n, data offset 0 (what ros2_control's
/// forward_command_controller reads: `data` in its `joints` order). Allocates only when `out`
/// must grow.
pub fn encode_commands(torques: &[f64], out: &mut Vec<u8>) {
    let mut w = Writer::new(out);
    let n = torques.len() as u32;
    w.u32(1);
    w.str(JOINTS_LABEL);
    w.u32(n);
    w.u32(n);
    w.u32(0);
    w.f64s(torques.iter().copied());
}

/// A decoded `std_msgs/msg/Float64MultiArray` (for clients and tests): the layout's dimensions
/// (label, size, stride), its data offset, the data.
#[derive(Clone, Debug, PartialEq)]
pub struct Float64MultiArray {
    /// `layout.dim`: label, size, stride.
    pub dim: Vec<(String, u32, u32)>,
    /// `layout.data_offset`.
    pub data_offset: u32,
    /// `data`.
    pub data: Vec<f64>,
}

impl Float64MultiArray {
    /// Decodes a payload.
    pub fn decode(bytes: &[u8]) -> Result<Float64MultiArray, FieldError> {
        let mut r = Reader::new(bytes)?;
        let n = r.count("layout.dim", 16)?;
        let mut dim = Vec::with_capacity(n);
        for _ in 0..n {
            let label = r.str("layout.dim.label", MAX_NAME)?.to_string();
            dim.push((label, r.u32("layout.dim.size")?, r.u32("layout.dim.stride")?));
        }
        let data_offset = r.u32("layout.data_offset")?;
        let data = r.f64s("data", MAX_PAYLOAD / 8)?;
        r.finish()?;
        Ok(Float64MultiArray { dim, data_offset, data: (0..data.len() / 8).map(|i| f64_at(data, i)).collect() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn joints(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn command_layout_is_byte_exact() {
        let mut out = Vec::new();
        encode_commands(&[1.5, -2.0], &mut out);
        let mut want = vec![0, 1, 0, 0];
        want.extend(1u32.to_le_bytes());
        want.extend(7u32.to_le_bytes());
        want.extend(b"joints\0");
        want.push(0); // to 4
        want.extend(2u32.to_le_bytes());
        want.extend(2u32.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        want.extend(2u32.to_le_bytes()); // data count, at offset 28 after the header: 8-aligned next
        want.extend(1.5f64.to_le_bytes());
        want.extend((-2.0f64).to_le_bytes());
        assert_eq!(out, want);
        let back = Float64MultiArray::decode(&out).unwrap();
        assert_eq!(back.dim, vec![("joints".to_string(), 2, 2)]);
        assert_eq!(back.data, vec![1.5, -2.0]);
    }

    #[test]
    fn picks_our_joints_from_a_superset_in_any_order() {
        let msg = RosJointState {
            stamp: (12, 500),
            frame_id: "base".into(),
            name: joints(&["gripper", "j2", "head_pan", "j1"]),
            position: vec![9.0, 0.2, 8.0, 0.1],
            velocity: vec![9.5, 2.0, 8.5, 1.0],
            effort: vec![],
        };
        let mut picker = JointStatePicker::new(&joints(&["j1", "j2"]));
        let mut state = JointState::default();
        let mut bytes = msg.encode();
        picker.decode_into(&bytes, 7, &mut state).unwrap();
        assert_eq!(state.name, joints(&["j1", "j2"]));
        assert_eq!(state.position, vec![0.1, 0.2]);
        assert_eq!(state.velocity, vec![1.0, 2.0]);
        assert_eq!((state.stamp_ns, state.seq), (12_000_000_500, 7));
        // A name written with length 0 (not valid CDR, but seen for "") is read as "".
        let mut zero = Vec::new();
        let mut w = Writer::new(&mut zero);
        w.i32(0);
        w.u32(0);
        w.u32(0); // frame_id of length 0
        w.u32(3);
        w.u32(0); // name[0] of length 0
        w.str("j1");
        w.str("j2");
        w.f64s([0.0, 0.1, 0.2].into_iter());
        w.f64s([0.0, 1.0, 2.0].into_iter());
        w.f64s([].into_iter());
        picker.decode_into(&zero, 1, &mut state).unwrap();
        assert_eq!(state.position, vec![0.1, 0.2]);
        // Trailing padding is tolerated, up to 7 bytes.
        bytes.extend([0; 4]);
        picker.decode_into(&bytes, 8, &mut state).unwrap();
        bytes.extend([0; 4]);
        assert!(picker.decode_into(&bytes, 8, &mut state).unwrap_err().to_string().contains("after the last field"));
    }

    #[test]
    fn refusals_name_the_field_and_joint() {
        let ours = joints(&["j1", "j2"]);
        let good = RosJointState { name: joints(&["j1", "j2"]), position: vec![0.1, 0.2], velocity: vec![1.0, 2.0], ..Default::default() };
        let err = |m: &RosJointState| {
            let mut state = JointState::default();
            JointStatePicker::new(&ours).decode_into(&m.encode(), 1, &mut state).unwrap_err()
        };
        let e = err(&RosJointState { name: joints(&["j1", "x"]), ..good.clone() });
        assert_eq!(e.field, "name");
        assert!(e.message.contains("'j2' is missing") && e.message.contains("[j1, x]"), "{e}");
        let e = err(&RosJointState { name: joints(&["j1", "j2", "j1"]), position: vec![0.0; 3], velocity: vec![0.0; 3], ..good.clone() });
        assert_eq!(e.field, "name[2]");
        let e = err(&RosJointState { position: vec![0.1, f64::NAN], ..good.clone() });
        assert_eq!(e.field, "position[1]");
        assert!(e.message.contains("j2"));
        let e = err(&RosJointState { velocity: vec![], ..good.clone() });
        assert_eq!(e.field, "velocity");
        assert!(e.message.contains("needs every joint's velocity"));
        let e = err(&RosJointState { stamp: (1, 1_000_000_000), ..good.clone() });
        assert_eq!(e.field, "header.stamp.nanosec");
        // Every truncation of a valid payload is refused by name, never read past its end.
        let bytes = good.encode();
        let mut state = JointState::default();
        let mut picker = JointStatePicker::new(&ours);
        for cut in 0..bytes.len() - 1 {
            let e = picker.decode_into(&bytes[..cut], 1, &mut state).unwrap_err();
            assert!(e.message.contains("truncated") || e.message.contains("header"), "cut {cut}: {e}");
        }
        let mut be = bytes.clone();
        be[1] = 0;
        assert!(picker.decode_into(&be, 1, &mut state).unwrap_err().message.contains("big-endian"));
        // A count larger than the payload is refused before anything is sized by it.
        let mut huge = bytes.clone();
        huge[20..24].copy_from_slice(&u32::MAX.to_le_bytes()); // the name count (after the header, the stamp and frame_id "")
        let e = picker.decode_into(&huge, 1, &mut state).unwrap_err();
        assert_eq!(e.field, "name");
    }
}
