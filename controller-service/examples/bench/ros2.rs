//! The ROS 2 path beside the native one (`--protocol ros2`, docs/ros2.md): a second service
//! process, a ROS 2 node on rmw_zenoh, gets the same states as `sensor_msgs/msg/JointState` (CDR,
//! with rmw_zenoh's 33-byte attachment) on its joint-state key, interleaved with the native states
//! in the same closed loop, and answers each with a `std_msgs/msg/Float64MultiArray` on its command
//! key. Its commands are matched to the states by the service's command sequence number (from 1,
//! one per command), and checked against the native service's command to the same state: the same
//! engine on the same states gives the same torques to the bit, so a mismatch means a lost or
//! refused state shifted the numbering (it is counted, and its latency left out).

use crate::measure::{figures, publisher, Figures};
use brace_service::codec::{read_attachment, Format, JointState};
use brace_service::ros2::cdr::{Float64MultiArray, JointStatePicker, RosJointState};
use brace_service::ros2::{graph, Ros2Settings, Ros2Wire};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Instant, SystemTime, UNIX_EPOCH};
use zenoh::{Session, Wait};

/// The ROS 2 service's robot id (its native keys, `status` and `config`, are under `brace/<id>/`).
pub const ROBOT_ID: &str = "bench-ros";

/// The GID of the benchmark's JointState publisher, in its attachments.
const GID: [u8; 16] = *b"brace-bench-ros2";

/// The keys of the defaults (domain 0, `/joint_states`, `/effort_controller/commands`).
pub fn wire() -> Result<Ros2Wire, String> {
    Ros2Settings::default().resolve()
}

/// `state` as a `sensor_msgs/msg/JointState` CDR payload: `header.stamp` from `stamp_ns`, no
/// frame id, no efforts (the service ignores them; ros2_control's broadcaster sends them).
pub fn joint_state(state: &JointState) -> Vec<u8> {
    RosJointState {
        stamp: (state.stamp_ns.div_euclid(1_000_000_000) as i32, state.stamp_ns.rem_euclid(1_000_000_000) as u32),
        frame_id: String::new(),
        name: state.name.clone(),
        position: state.position.clone(),
        velocity: state.velocity.clone(),
        effort: Vec::new(),
    }
    .encode()
}

/// The ROS 2 service's Zenoh config: `user` (json5) if given, with `connect.endpoints` emptied, so
/// that the node connects to no router (rmw_zenohd's `tcp/127.0.0.1:7447` by default) and the
/// benchmark's client reaches it on its `--listen` endpoint directly. Written to `out`.
pub fn zenoh_config(user: Option<&Path>, out: &Path) -> Result<(), String> {
    let mut value = match user {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            json5::from_str::<Value>(&text).map_err(|e| format!("{}: not json5: {e}", path.display()))?
        }
        None => Value::Object(Default::default()),
    };
    let Some(root) = value.as_object_mut() else { return Err("--zenoh-config: expected a json5 object".into()) };
    let connect = root.entry("connect").or_insert_with(|| Value::Object(Default::default()));
    let Some(connect) = connect.as_object_mut() else { return Err("--zenoh-config: `connect` is not an object".into()) };
    connect.insert("endpoints".into(), Value::Array(Vec::new()));
    std::fs::write(out, serde_json::to_string_pretty(&value).expect("json serialises")).map_err(|e| format!("{}: {e}", out.display()))
}

/// A file removed when dropped.
pub struct TempFile(pub PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The ROS 2 path of the closed loop: JointStates out, Float64MultiArrays back.
pub struct RosProbe {
    states: zenoh::pubsub::Publisher<'static>,
    _commands: zenoh::pubsub::Subscriber<()>,
    rx: mpsc::Receiver<(i64, Instant, Vec<f64>)>,
    sent: Vec<Option<Instant>>,
    got: Vec<Option<Instant>>,
    data: Vec<Option<Vec<f64>>>,
}

/// How the ROS 2 commands compare with the native ones, state by state.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Agreement {
    /// Commands equal to the native command to the same state, to the bit.
    pub equal: usize,
    /// Commands that differ (left out of the latency figures).
    pub differ: usize,
    /// ROS commands to states whose native command is missing.
    pub unmatched: usize,
}

impl RosProbe {
    /// Publisher and subscriber on `wire`'s keys (the publisher with the native states' QoS).
    pub fn new(session: &Session, wire: &Ros2Wire, count: usize) -> Result<RosProbe, String> {
        let (tx, rx) = mpsc::channel();
        let commands = session
            .declare_subscriber(wire.commands_key.clone())
            .callback(move |sample| {
                let at = Instant::now();
                let Ok(a) = graph::read_attachment(sample.attachment().map(|a| a.to_bytes()).as_deref()) else { return };
                if let Ok(m) = Float64MultiArray::decode(&sample.payload().to_bytes()) {
                    let _ = tx.send((a.seq, at, m.data));
                }
            })
            .wait()
            .map_err(|e| format!("subscriber {}: {e}", wire.commands_key))?;
        Ok(RosProbe {
            states: publisher(session, &wire.joint_states_key)?,
            _commands: commands,
            rx,
            sent: vec![None; count],
            got: vec![None; count],
            data: vec![None; count],
        })
    }

    /// Sends state `k` (CDR `bytes`), rmw_zenoh's attachment with sequence number k + 1 and the
    /// wall clock, no encoding (as rmw_zenoh publishes).
    pub fn ping(&mut self, k: usize, bytes: &[u8]) -> Result<(), String> {
        let wall = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64);
        let attachment = graph::attachment(k as i64 + 1, wall, &GID);
        self.sent[k] = Some(Instant::now());
        self.states.put(bytes.to_vec()).attachment(&attachment[..]).wait().map_err(|e| e.to_string())
    }

    /// Files the commands received so far: command n answers state n - 1.
    pub fn drain(&mut self) {
        while let Ok((seq, at, data)) = self.rx.try_recv() {
            let Some(k) = usize::try_from(seq - 1).ok().filter(|&k| k < self.got.len()) else { continue };
            if self.got[k].is_none() {
                self.got[k] = Some(at);
                self.data[k] = Some(data);
            }
        }
    }

    /// Latency figures, leaving out the commands whose torques differ from `native`'s (state by
    /// state), and the agreement.
    pub fn figures(&self, rate: f64, native: &[Option<Vec<f64>>]) -> (Figures, Agreement) {
        let (got, agreement) = agree(&self.got, &self.data, native);
        (figures("ROS 2 JointState -> command", rate, &self.sent, &got), agreement)
    }
}

/// The arrivals whose torques equal the native command's to the same state (bitwise), and the
/// counts.
fn agree(got: &[Option<Instant>], data: &[Option<Vec<f64>>], native: &[Option<Vec<f64>>]) -> (Vec<Option<Instant>>, Agreement) {
    let mut a = Agreement::default();
    let kept = got
        .iter()
        .zip(data)
        .enumerate()
        .map(|(k, (g, d))| {
            let (Some(g), Some(d)) = (g, d) else { return None };
            match native.get(k).and_then(Option::as_ref) {
                None => {
                    a.unmatched += 1;
                    Some(*g)
                }
                Some(n) if n.len() == d.len() && n.iter().zip(d).all(|(x, y)| x.to_bits() == y.to_bits()) => {
                    a.equal += 1;
                    Some(*g)
                }
                Some(_) => {
                    a.differ += 1;
                    None
                }
            }
        })
        .collect();
    (kept, a)
}

/// The input side of both paths in this process, back to back over `states` (encoded in `format`):
/// median and p99 (us) per state of the native decode (attachment, `JointState::decode_into`) and
/// of the ROS 2 one (key check, rmw_zenoh attachment, `JointStatePicker`), on the same states.
pub fn decode_time(format: Format, states: &[Vec<u8>], joints: &[String]) -> Result<[(f64, f64); 2], String> {
    let wire = wire()?;
    let mut state = JointState::default();
    let mut picker = JointStatePicker::new(joints);
    let native_attachment = brace_service::codec::attachment(1, 0, "0123456789abcdef0123456789abcdef");
    let ros_attachment = graph::attachment(1, 0, &GID);
    let cdr: Vec<Vec<u8>> = states
        .iter()
        .map(|b| state.decode_into(format, b).map(|_| joint_state(&state)).map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    let mut native = Vec::with_capacity(states.len());
    let mut ros = Vec::with_capacity(states.len());
    for (b, c) in states.iter().zip(&cdr) {
        let t = Instant::now();
        read_attachment(native_attachment.as_slice()).map_err(|e| e.to_string())?;
        state.decode_into(format, b).map_err(|e| e.to_string())?;
        native.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        wire.check_state_key(&wire.joint_states_key).map_err(|e| e.to_string())?;
        let a = graph::read_attachment(Some(&ros_attachment[..])).map_err(|e| e.to_string())?;
        picker.decode_into(c, a.seq as u64, &mut state).map_err(|e| e.to_string())?;
        ros.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (v[n / 2], v[((0.99 * (n - 1) as f64).round() as usize).min(n - 1)])
        }
    };
    Ok([stats(&mut native), stats(&mut ros)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_reads_back_through_the_services_picker() {
        let state = JointState {
            stamp_ns: 3_000_000_007,
            seq: 0,
            name: vec!["a".into(), "b".into()],
            position: vec![0.5, -1.0],
            velocity: vec![2.0, 0.25],
            wrench: None,
        };
        let mut back = JointState::default();
        JointStatePicker::new(&["b".to_string(), "a".to_string()]).decode_into(&joint_state(&state), 9, &mut back).unwrap();
        assert_eq!((back.stamp_ns, back.seq), (3_000_000_007, 9));
        assert_eq!((back.position, back.velocity), (vec![-1.0, 0.5], vec![0.25, 2.0]));
    }

    #[test]
    fn config_empties_connect_and_keeps_the_rest() {
        let dir = std::env::temp_dir();
        let user = TempFile(dir.join(format!("brace-bench-test-user-{}.json5", std::process::id())));
        std::fs::write(&user.0, "{ connect: { endpoints: ['tcp/127.0.0.1:7447'], timeout_ms: 5 }, transport: { x: 1 } }").unwrap();
        let out = TempFile(dir.join(format!("brace-bench-test-out-{}.json5", std::process::id())));
        zenoh_config(Some(&user.0), &out.0).unwrap();
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&out.0).unwrap()).unwrap();
        assert_eq!(v["connect"]["endpoints"], serde_json::json!([]));
        assert_eq!((v["connect"]["timeout_ms"].as_i64(), v["transport"]["x"].as_i64()), (Some(5), Some(1)));
        zenoh_config(None, &out.0).unwrap();
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&out.0).unwrap()).unwrap();
        assert_eq!(v, serde_json::json!({ "connect": { "endpoints": [] } }));
    }

    #[test]
    fn agreement_keeps_equal_and_unmatched_and_drops_the_differing() {
        let t = Instant::now();
        let got = vec![Some(t), Some(t), Some(t), None];
        let data = vec![Some(vec![1.0, 2.0]), Some(vec![1.0, 2.5]), Some(vec![3.0]), None];
        let native = vec![Some(vec![1.0, 2.0]), Some(vec![1.0, 2.0]), None, Some(vec![0.0])];
        let (kept, a) = agree(&got, &data, &native);
        assert_eq!(kept, vec![Some(t), None, Some(t), None]);
        assert_eq!((a.equal, a.differ, a.unmatched), (1, 1, 1));
    }
}
