//! The command message: the controller's answer to one state.
//!
//! Its fields are the state's `stamp_ns` and `seq`, the physical joint `name`s (chain order), then
//! one field per declared output of the runtime (`brace_control::runtime::declare`), in the
//! declarations' order and under their names (`tau` is `effort`, as in ROS's JointState). Nothing
//! here lists outputs: a new declaration is a new field, in JSON, in the zenoh-ext tuple
//! ([`tuple`]), in the configuration reply's description ([`layout_json`]) and in
//! docs/protocol.md. How each declaration becomes a field:
//!
//! | declaration                      | field        | JSON             | zenoh-ext     |
//! |----------------------------------|--------------|------------------|---------------|
//! | scalar, real                     | [`FieldType::Number`]  | number | `float`       |
//! | per joint or axis, real          | [`FieldType::Numbers`] | array of numbers | `list[float]` |
//! | per physical joint, Boolean      | [`FieldType::Names`]   | array of the joint names set | `list[str]` |
//! | scalar enumeration               | [`FieldType::Item`]    | item name | `str`         |
//!
//! Per-joint lists follow the configuration reply's `joints` (physical) or `virtual_joints`.

use crate::codec::{from_json, FieldError, Format, MAX_JOINTS, MAX_NAME, MAX_PAYLOAD};
use crate::zext::{Reader, Writer};
use brace_control::runtime::declare::{self, Access, Declaration, Extent, VariableType};
use brace_control::runtime::RuntimeOutputs;
use serde_json::{json, Map, Value};
use std::io::Write as _;

/// How a declared output is carried in the message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// One number.
    Number,
    /// One number per component.
    Numbers,
    /// The names of the joints whose flag is set.
    Names,
    /// The name of an enumeration item.
    Item,
}

/// One field of the command after `stamp_ns`, `seq` and `name`.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// The output it carries.
    pub declaration: &'static Declaration,
    /// How.
    pub ty: FieldType,
}

impl Field {
    fn of(declaration: &'static Declaration) -> Field {
        let ty = match (declaration.extent, declaration.ty) {
            (Extent::Scalar, VariableType::Enumeration(_)) => FieldType::Item,
            (Extent::Scalar, _) => FieldType::Number,
            (_, VariableType::Boolean) => FieldType::Names,
            _ => FieldType::Numbers,
        };
        Field { declaration, ty }
    }

    /// The field's name in the message.
    pub fn name(&self) -> &'static str {
        self.declaration.field()
    }

    /// Its type in the zenoh-ext tuple, as a Python type for `zenoh.ext`.
    pub fn python_type(&self) -> &'static str {
        match self.ty {
            FieldType::Number => "float",
            FieldType::Numbers => "list[float]",
            FieldType::Names => "list[str]",
            FieldType::Item => "str",
        }
    }

    /// Which joint list a per-joint field follows: `physical`, `virtual` or `all`.
    pub fn joints(&self) -> Option<&'static str> {
        match self.declaration.extent {
            Extent::Physical => Some("physical"),
            Extent::Virtual => Some("virtual"),
            Extent::AllJoints => Some("all"),
            Extent::Scalar | Extent::Axes(_) => None,
        }
    }

    /// Components for `n` physical and `nv` virtual joints.
    fn count(&self, n: usize, nv: usize) -> usize {
        match self.declaration.extent {
            Extent::Scalar => 1,
            Extent::Axes(axes) => axes.len(),
            Extent::Physical => n,
            Extent::Virtual => nv,
            Extent::AllJoints => n + nv,
        }
    }

    fn read(&self, outputs: &RuntimeOutputs, index: usize) -> f64 {
        match self.declaration.access {
            Access::Output { read, .. } => read(outputs, index),
            _ => unreachable!("command fields are outputs"),
        }
    }

    fn write(&self, outputs: &mut RuntimeOutputs, index: usize, value: f64) {
        if let Access::Output { write, .. } = self.declaration.access {
            write(outputs, index, value);
        }
    }

    fn items(&self) -> &'static [&'static str] {
        match self.declaration.ty {
            VariableType::Enumeration(items) => items,
            _ => &[],
        }
    }
}

/// The fields after `stamp_ns`, `seq` and `name`: every declared output, in order.
pub fn fields() -> impl Iterator<Item = Field> {
    declare::all().filter(|d| d.is_output()).map(Field::of)
}

/// The command's zenoh-ext layout, as a Python type for `zenoh.ext.z_deserialize`.
pub fn tuple() -> String {
    let mut s = String::from("(Int64 stamp_ns, UInt64 seq, list[str] name");
    for f in fields() {
        s.push_str(&format!(", {} {}", f.python_type(), f.name()));
    }
    s.push(')');
    s
}

/// The command's description for the configuration reply: the tuple and every field with its
/// type, the output it carries (`variable`, the FMU's name) and the joint list it follows.
pub fn layout_json() -> Value {
    let mut list = vec![
        json!({"name": "stamp_ns", "type": "Int64"}),
        json!({"name": "seq", "type": "UInt64"}),
        json!({"name": "name", "type": "list[str]", "joints": "physical"}),
    ];
    for f in fields() {
        let mut entry = json!({"name": f.name(), "variable": f.declaration.name, "type": f.python_type()});
        if let Some(joints) = f.joints() {
            entry["joints"] = json!(joints);
        }
        if f.ty == FieldType::Item {
            entry["items"] = json!(f.items());
        }
        list.push(entry);
    }
    json!({"tuple": tuple(), "fields": list})
}

/// A torque command: the state's stamp and sequence number, the joint names and the outputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// The state's stamp (ns).
    pub stamp_ns: i64,
    /// The state's sequence number.
    pub seq: u64,
    /// Physical joint names, chain order.
    pub name: Vec<String>,
    /// Every output of the step (`outputs.tau` is the message's `effort`).
    pub outputs: RuntimeOutputs,
}

/// One decoded field, before the sizes are known.
enum Decoded<'a> {
    Number(f64),
    Numbers(Vec<f64>),
    Names(Vec<&'a str>),
    Item(&'a str),
}

impl Command {
    /// A zero command for these joints and this many virtual joints.
    pub fn new(name: Vec<String>, virtual_joints: usize) -> Command {
        let outputs = RuntimeOutputs::new(name.len(), virtual_joints);
        Command { stamp_ns: 0, seq: 0, name, outputs }
    }

    fn virtual_joints(&self) -> usize {
        self.outputs.q_virtual.len()
    }

    /// Encodes into `out` (cleared first). Allocates only when `out` must grow.
    pub fn encode_into(&self, format: Format, out: &mut Vec<u8>) {
        out.clear();
        match format {
            Format::Json => self.json_into(out),
            Format::ZenohExt => {
                let mut w = Writer { bytes: std::mem::take(out) };
                self.zext_into(&mut w);
                *out = w.bytes;
            }
        }
    }

    fn json_into(&self, out: &mut Vec<u8>) {
        let (n, nv) = (self.name.len(), self.virtual_joints());
        // Writing into a Vec cannot fail; numbers are serde_json's (shortest round trip, null
        // for a non-finite value), strings escaped by it.
        let _ = write!(out, "{{\"stamp_ns\":{},\"seq\":{},\"name\":", self.stamp_ns, self.seq);
        let _ = serde_json::to_writer(&mut *out, &self.name);
        for f in fields() {
            let _ = write!(out, ",\"{}\":", f.name());
            match f.ty {
                FieldType::Number => {
                    let _ = serde_json::to_writer(&mut *out, &f.read(&self.outputs, 0));
                }
                FieldType::Numbers => {
                    out.push(b'[');
                    for i in 0..f.count(n, nv) {
                        if i > 0 {
                            out.push(b',');
                        }
                        let _ = serde_json::to_writer(&mut *out, &f.read(&self.outputs, i));
                    }
                    out.push(b']');
                }
                FieldType::Names => {
                    out.push(b'[');
                    let mut first = true;
                    for (i, name) in self.name.iter().enumerate() {
                        if f.read(&self.outputs, i) != 0.0 {
                            if !first {
                                out.push(b',');
                            }
                            first = false;
                            let _ = serde_json::to_writer(&mut *out, name);
                        }
                    }
                    out.push(b']');
                }
                FieldType::Item => {
                    let item = f.items().get((f.read(&self.outputs, 0) as usize).wrapping_sub(1)).copied().unwrap_or("");
                    let _ = serde_json::to_writer(&mut *out, item);
                }
            }
        }
        out.push(b'}');
    }

    fn zext_into(&self, w: &mut Writer) {
        let (n, nv) = (self.name.len(), self.virtual_joints());
        w.i64(self.stamp_ns);
        w.u64(self.seq);
        w.strs(&self.name);
        for f in fields() {
            match f.ty {
                FieldType::Number => w.f64(f.read(&self.outputs, 0)),
                FieldType::Numbers => {
                    let count = f.count(n, nv);
                    w.len(count);
                    for i in 0..count {
                        w.f64(f.read(&self.outputs, i));
                    }
                }
                FieldType::Names => {
                    w.len((0..n).filter(|&i| f.read(&self.outputs, i) != 0.0).count());
                    for (i, name) in self.name.iter().enumerate() {
                        if f.read(&self.outputs, i) != 0.0 {
                            w.str(name);
                        }
                    }
                }
                FieldType::Item => {
                    w.str(f.items().get((f.read(&self.outputs, 0) as usize).wrapping_sub(1)).copied().unwrap_or(""));
                }
            }
        }
    }

    /// Decodes (for clients and tests): every field checked, named in the error.
    pub fn decode(format: Format, bytes: &[u8]) -> Result<Command, FieldError> {
        if bytes.len() > MAX_PAYLOAD {
            return Err(FieldError::new("payload", format!("{} bytes; at most {MAX_PAYLOAD}", bytes.len())));
        }
        match format {
            Format::Json => {
                let map: Map<String, Value> = from_json(bytes)?;
                Self::from_json_map(&map)
            }
            Format::ZenohExt => {
                let mut r = Reader::new(bytes);
                let stamp_ns = r.i64("stamp_ns")?;
                let seq = r.u64("seq")?;
                let n = r.len("name", MAX_JOINTS)?;
                let mut name = Vec::with_capacity(n);
                for i in 0..n {
                    name.push(r.str_at("name", i, MAX_NAME)?.to_string());
                }
                let mut decoded = Vec::new();
                for f in fields() {
                    decoded.push(match f.ty {
                        FieldType::Number => Decoded::Number(r.f64(f.name())?),
                        FieldType::Numbers => {
                            let mut v = Vec::new();
                            r.f64s_into(f.name(), MAX_JOINTS, &mut v)?;
                            Decoded::Numbers(v)
                        }
                        FieldType::Names => {
                            let count = r.len(f.name(), MAX_JOINTS)?;
                            let mut v = Vec::with_capacity(count);
                            for i in 0..count {
                                v.push(r.str_at(f.name(), i, MAX_NAME)?);
                            }
                            Decoded::Names(v)
                        }
                        FieldType::Item => Decoded::Item(r.str(f.name(), MAX_NAME)?),
                    });
                }
                r.finish()?;
                Self::assemble(stamp_ns, seq, name, decoded)
            }
        }
    }

    fn from_json_map<'a>(map: &'a Map<String, Value>) -> Result<Command, FieldError> {
        let known: Vec<&str> = ["stamp_ns", "seq", "name"].into_iter().chain(fields().map(|f| f.name())).collect();
        if let Some(key) = map.keys().find(|k| !known.contains(&k.as_str())) {
            return Err(FieldError::new(key.as_str(), format!("unknown field; a command has {}", known.join(", "))));
        }
        let get = |field: &str| -> Result<&'a Value, FieldError> { map.get(field).ok_or_else(|| FieldError::new(field, "missing field")) };
        let number = |field: &str, v: &Value| v.as_f64().ok_or_else(|| FieldError::new(field, format!("not a number: {v}")));
        let list = |field: &str| -> Result<&'a Vec<Value>, FieldError> {
            let v = get(field)?;
            let a = v.as_array().ok_or_else(|| FieldError::new(field, format!("not an array: {v}")))?;
            if a.len() > MAX_JOINTS {
                return Err(FieldError::new(field, format!("{} entries; at most {MAX_JOINTS}", a.len())));
            }
            Ok(a)
        };
        let string = |field: &str, v: &'a Value| -> Result<&'a str, FieldError> {
            v.as_str().ok_or_else(|| FieldError::new(field, format!("not a string: {v}")))
        };
        let stamp_ns = get("stamp_ns")?.as_i64().ok_or_else(|| FieldError::new("stamp_ns", "not an integer"))?;
        let seq = get("seq")?.as_u64().ok_or_else(|| FieldError::new("seq", "not an unsigned integer"))?;
        let name = list("name")?.iter().enumerate().map(|(i, v)| string(&format!("name[{i}]"), v).map(str::to_string));
        let name = name.collect::<Result<Vec<_>, _>>()?;
        let mut decoded = Vec::new();
        for f in fields() {
            let field = f.name();
            decoded.push(match f.ty {
                FieldType::Number => Decoded::Number(number(field, get(field)?)?),
                FieldType::Numbers => {
                    let values = list(field)?.iter().enumerate().map(|(i, v)| number(&format!("{field}[{i}]"), v));
                    Decoded::Numbers(values.collect::<Result<_, _>>()?)
                }
                FieldType::Names => {
                    let values = list(field)?.iter().enumerate().map(|(i, v)| string(&format!("{field}[{i}]"), v));
                    Decoded::Names(values.collect::<Result<_, _>>()?)
                }
                FieldType::Item => Decoded::Item(string(field, get(field)?)?),
            });
        }
        Self::assemble(stamp_ns, seq, name, decoded)
    }

    /// Checks the sizes against the joint names (per-joint lists) and each other (virtual-joint
    /// lists), then writes every value into the outputs.
    fn assemble(stamp_ns: i64, seq: u64, name: Vec<String>, decoded: Vec<Decoded<'_>>) -> Result<Command, FieldError> {
        let n = name.len();
        let mut nv = None;
        for (f, d) in fields().zip(&decoded) {
            if let (Decoded::Numbers(v), Extent::Virtual) = (d, f.declaration.extent) {
                match nv {
                    None => nv = Some(v.len()),
                    Some(m) if m != v.len() => {
                        return Err(FieldError::new(f.name(), format!("{} values; the other virtual-joint lists have {m}", v.len())))
                    }
                    _ => {}
                }
            }
        }
        let nv = nv.unwrap_or(0);
        let mut command = Command::new(name, nv);
        command.stamp_ns = stamp_ns;
        command.seq = seq;
        for (f, d) in fields().zip(decoded) {
            match d {
                Decoded::Number(v) => f.write(&mut command.outputs, 0, v),
                Decoded::Numbers(v) => {
                    let count = f.count(n, nv);
                    if v.len() != count {
                        return Err(FieldError::new(f.name(), format!("{} values; expected {count}", v.len())));
                    }
                    for (i, x) in v.into_iter().enumerate() {
                        f.write(&mut command.outputs, i, x);
                    }
                }
                Decoded::Names(set) => {
                    for s in set {
                        let i = command.name.iter().position(|j| j == s);
                        let i = i.ok_or_else(|| FieldError::new(f.name(), format!("'{s}' is not one of the command's joints")))?;
                        f.write(&mut command.outputs, i, 1.0);
                    }
                }
                Decoded::Item(s) => {
                    let i = f.items().iter().position(|&item| item == s);
                    let i = i.ok_or_else(|| FieldError::new(f.name(), format!("'{s}' is not one of {}", f.items().join(", "))))?;
                    f.write(&mut command.outputs, 0, i as f64 + 1.0);
                }
            }
        }
        Ok(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Command {
        let mut c = Command::new(vec!["a".into(), "b\"q".into(), "c".into()], 2);
        c.stamp_ns = -5;
        c.seq = 9;
        let o = &mut c.outputs;
        o.tau.copy_from_slice(&[1.5, -2.25, 1e-300]);
        o.tau_external.copy_from_slice(&[0.1, 0.2, 0.3]);
        o.torque_cost = 4.0;
        o.position_error = 1e-9;
        o.q_virtual.copy_from_slice(&[0.5, -0.5]);
        o.qd_virtual.copy_from_slice(&[0.25, 0.0]);
        o.virtual_limit_excursion[1] = 0.01;
        o.position_shortfall = 0.125;
        o.disturbance.copy_from_slice(&[0.5, 0.0, -1.0]);
        o.safety.saturated[1] = true;
        o.safety.rate_limited[0] = true;
        o.safety.rate_limited[2] = true;
        o.status = brace_control::runtime::Status::SafetyActive;
        c
    }

    #[test]
    fn both_encodings_round_trip_every_output() {
        let c = sample();
        for format in [Format::Json, Format::ZenohExt] {
            let mut out = Vec::new();
            c.encode_into(format, &mut out);
            assert_eq!(Command::decode(format, &out).unwrap(), c, "{format:?}");
        }
    }

    #[test]
    fn zext_matches_z_serialize() {
        // zenoh-ext writes a tuple as its elements one after the other, so nested tuples give the
        // bytes of the flat one.
        let c = sample();
        let mut bytes = Vec::new();
        c.encode_into(Format::ZenohExt, &mut bytes);
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let z = zenoh_ext::z_serialize(&(
            (-5i64, 9u64, names(&["a", "b\"q", "c"])),
            (vec![1.5f64, -2.25, 1e-300], vec![0.1f64, 0.2, 0.3], 4.0f64, 0.0f64, 1e-9f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64),
            (vec![0.5f64, -0.5], vec![0.25f64, 0.0], vec![0.0f64, 0.01], 0.125f64, 0.0f64, vec![0.5f64, 0.0, -1.0]),
            (names(&["b\"q"]), names(&["a", "c"]), "safety_active".to_string()),
        ));
        assert_eq!(bytes, z.to_bytes().as_ref());
    }

    #[test]
    fn json_fields_are_the_declared_outputs_with_their_names() {
        let c = sample();
        let mut out = Vec::new();
        c.encode_into(Format::Json, &mut out);
        let v: Value = serde_json::from_slice(&out).unwrap();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut expected = vec!["stamp_ns", "seq", "name"];
        expected.extend(fields().map(|f| f.name()));
        let mut sorted = keys.clone();
        sorted.sort();
        expected.sort();
        assert_eq!(sorted, expected);
        assert_eq!(v["effort"], json!([1.5, -2.25, 1e-300]));
        assert_eq!(v["saturated"], json!(["b\"q"]));
        assert_eq!(v["rate_limited"], json!(["a", "c"]));
        assert_eq!(v["status"], json!("safety_active"));
        assert_eq!(v["virtual_limit_excursion"], json!([0.0, 0.01]));
    }

    #[test]
    fn the_tuple_names_every_field_in_order() {
        let t = tuple();
        assert!(t.starts_with("(Int64 stamp_ns, UInt64 seq, list[str] name, list[float] effort, list[float] tau_R, float h,"), "{t}");
        assert!(t.ends_with("list[str] saturated, list[str] rate_limited, str status)"), "{t}");
        let layout = layout_json();
        assert_eq!(layout["fields"].as_array().unwrap().len(), 3 + fields().count());
        assert_eq!(layout["fields"][3], json!({"name": "effort", "variable": "tau", "type": "list[float]", "joints": "physical"}));
    }

    #[test]
    fn bad_commands_name_the_field() {
        let c = sample();
        let mut out = Vec::new();
        c.encode_into(Format::Json, &mut out);
        let good: Value = serde_json::from_slice(&out).unwrap();
        let cases: [(&str, Value, &str); 5] = [
            ("status", json!("maybe"), "status"),
            ("saturated", json!(["z"]), "saturated"),
            ("effort", json!([1.0]), "effort"),
            ("qd_virtual", json!([1.0, 2.0, 3.0]), "qd_virtual"),
            ("extra", json!(1), "extra"),
        ];
        for (key, value, field) in cases {
            let mut bad = good.clone();
            bad[key] = value;
            let e = Command::decode(Format::Json, &serde_json::to_vec(&bad).unwrap()).unwrap_err();
            assert_eq!(e.field, field, "{key}: {e}");
        }
        let mut bad = good.clone();
        bad.as_object_mut().unwrap().remove("h");
        assert_eq!(Command::decode(Format::Json, &serde_json::to_vec(&bad).unwrap()).unwrap_err().field, "h");
        c.encode_into(Format::ZenohExt, &mut out);
        for cut in [1, 8, 20, out.len() - 1] {
            assert!(Command::decode(Format::ZenohExt, &out[..cut]).is_err(), "cut at {cut}");
        }
    }
}
