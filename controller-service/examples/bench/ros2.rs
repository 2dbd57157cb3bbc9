//! The ROS 2 path beside the native one (`--protocol ros2`, docs/ros2.md). One service process,
//! one Zenoh session, serves two controllers of the same scenario and method: the native one
//! (`bench`) and a ROS 2 node on rmw_zenoh (`bench-ros`; `serve --ros2-robot-id`, or a
//! `--config` file with a `protocol = "ros2"` controller for the shipped program). Each gets the
//! same states, the ROS one as `sensor_msgs/msg/JointState` (CDR, rmw_zenoh's 33-byte attachment)
//! on its joint-state key, and answers each with a `std_msgs/msg/Float64MultiArray` on its command
//! key.
//!
//! Fairness: same process, session, threads and client; in every period the two states go out one
//! at the tick and one a slot (a quarter of a period, with the two echoes) later, the native one
//! first in even periods and the ROS one first in odd ones ([`crate::measure::native_first`]), so
//! each path has each slot in half the periods (the idle CPU wakes differently for the first
//! message of a period than for one 250 us later). The figures are given per slot as well as
//! overall, and the paired difference state by state (ROS minus native to the same state, half of
//! them with ROS first).
//!
//! Its commands are matched to the states by the service's command sequence number (from 1, one
//! per command), and checked against the native controller's command to the same state: the same
//! engine on the same states gives the same torques to the bit, so a mismatch means a lost or
//! refused state shifted the numbering (it is counted, and its latency left out).

use crate::measure::{figures, native_first, publisher, Figures};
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

/// The keys of the bare echo on ROS-shaped keys (`--ros-split`): the subscription (the exact key,
/// as the ROS controller's), the ping key and the pong key, each as long as the ROS controller's
/// own (`joint_states` -> `jecho_states`, `effort_controller` -> `effort_echo_ctrlr`).
pub fn echo_keys() -> Result<(String, String, String), String> {
    let w = wire()?;
    let long = |key: &str, from: &str, to: &str| {
        debug_assert_eq!(from.len(), to.len());
        key.replacen(from, to, 1)
    };
    let ping = long(&w.joint_states_key, "joint_states", "jecho_states");
    Ok((ping.clone(), ping, long(&w.commands_key, "effort_controller", "effort_echo_ctrlr")))
}

/// The size of the ROS 2 controller's command for `joints` joints (bytes).
pub fn command_bytes(joints: usize) -> usize {
    let mut out = Vec::new();
    brace_service::ros2::cdr::encode_commands(&vec![0.0; joints], &mut out);
    out.len()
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
    /// The commands in arrival order: the service's sequence number, when, the torques.
    commands: Vec<(i64, Instant, Vec<f64>)>,
}

/// How the ROS 2 commands compare with the native ones, state by state. Until a state goes
/// unanswered on either path, the two controllers have had the same states and must agree to the
/// bit; after one controller missed a state its history (warm start, filters) differs, and so do
/// the torques, in the last digits.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Agreement {
    /// Commands equal to the native command to the same state, to the bit.
    pub equal: usize,
    /// Commands within 1e-9 (relative) of it but not equal, all after a lost state (kept).
    pub rounding: usize,
    /// Commands that differ more (left out of the latency figures: a shifted numbering).
    pub differ: usize,
    /// ROS commands to states whose native command is missing (kept).
    pub unmatched: usize,
    /// The first state without an answer on one of the paths (none: every state answered on both).
    pub first_loss: Option<usize>,
    /// Commands not equal to the bit before `first_loss`: must be 0.
    pub unequal_before_loss: usize,
    /// Times the numbering was found shifted (ROS states lost before the service) and re-synced.
    pub resyncs: usize,
}

/// How far ahead [`assign`] looks for the state a command answers.
const RESYNC_WINDOW: usize = 8;

/// The state each ROS command answers. The service numbers its commands from 1, one per state it
/// answered: command n answers state n - 1 + d, d the number of ROS states lost so far, which
/// never decreases. When a command's torques are not the native command's to state n - 1 + d to
/// the bit but are, to the bit, those to a later state (at most [`RESYNC_WINDOW`] on, and sent
/// before the command arrived), d grows to match; else, when none is equal to the bit (after a
/// lost state one controller's history differs from the other's in the last digits), when a later
/// state's torques are within 1e-9 and nearer than state n - 1 + d's. Returns the arrival instant and
/// torques per state, and how often d grew.
#[allow(clippy::type_complexity)]
fn assign(
    commands: &[(i64, Instant, Vec<f64>)],
    sent: &[Option<Instant>],
    native: &[Option<Vec<f64>>],
) -> (Vec<Option<Instant>>, Vec<Option<Vec<f64>>>, usize) {
    let count = sent.len();
    let (mut got, mut data) = (vec![None; count], vec![None; count]);
    let (mut d, mut resyncs) = (0usize, 0usize);
    let bits = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    let close = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-9 * x.abs().max(1.0));
    let far = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs() / x.abs().max(1.0)).fold(0.0, f64::max);
    for (seq, at, torques) in commands {
        let Some(k) = usize::try_from(seq - 1).ok().map(|n| n + d).filter(|&k| k < count) else { continue };
        let candidates = (k + 1..(k + 1 + RESYNC_WINDOW).min(count)).filter(|&j| sent[j].is_some_and(|s| s <= *at));
        let native_at = |j: usize| native.get(j).and_then(Option::as_deref);
        let here_bits = native_at(k).is_some_and(|n| bits(n, torques));
        let later = if here_bits {
            None
        } else {
            candidates.clone().find(|&j| native_at(j).is_some_and(|n| bits(n, torques))).or_else(|| {
                // None equal to the bit: the nearest of the states within 1e-9, state k on a tie.
                let err = |j: usize| native_at(j).filter(|n| close(n, torques)).map(|n| far(n, torques));
                let best = candidates.clone().filter_map(|j| Some((err(j)?, j))).min_by(|a, b| a.0.total_cmp(&b.0));
                best.filter(|&(e, _)| err(k).is_none_or(|here| e < here)).map(|(_, j)| j)
            })
        };
        let k = match later {
            Some(j) => {
                d += j - k;
                resyncs += 1;
                j
            }
            None => k,
        };
        if got[k].is_none() {
            got[k] = Some(*at);
            data[k] = Some(torques.clone());
        }
    }
    (got, data, resyncs)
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
            commands: Vec::with_capacity(count),
        })
    }

    /// Sends state `k` (CDR `bytes`), rmw_zenoh's attachment with sequence number k + 1 and the
    /// wall clock, no encoding (as rmw_zenoh publishes).
    pub fn ping(&mut self, k: usize, bytes: Vec<u8>) -> Result<(), String> {
        let wall = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64);
        let attachment = graph::attachment(k as i64 + 1, wall, &GID);
        self.sent[k] = Some(Instant::now());
        self.states.put(bytes).attachment(&attachment[..]).wait().map_err(|e| e.to_string())
    }

    /// Keeps the commands received so far.
    pub fn drain(&mut self) {
        self.commands.extend(self.rx.try_iter());
    }

    /// The comparison with the native path (its send and receive instants and torques, state
    /// by state), leaving out the ROS commands whose torques differ from the native command's.
    pub fn compare(
        &self,
        rate: f64,
        native_sent: &[Option<Instant>],
        native_got: &[Option<Instant>],
        native: &[Option<Vec<f64>>],
    ) -> Comparison {
        let (got, data, resyncs) = assign(&self.commands, &self.sent, native);
        let (got, mut agreement) = agree(&got, &data, native);
        agreement.resyncs = resyncs;
        // Slot 0 (first in the period): native in the periods native_first says, ROS in the others.
        let only = |v: &[Option<Instant>], first: bool| -> Vec<Option<Instant>> {
            v.iter().enumerate().map(|(k, s)| if native_first(k) == first { *s } else { None }).collect()
        };
        let lat = |s: &Option<Instant>, g: &Option<Instant>| match (s, g) {
            (Some(s), Some(g)) => Some(g.saturating_duration_since(*s).as_secs_f64() * 1e6),
            _ => None,
        };
        let mut paired: Vec<f64> = (0..self.sent.len().min(native_sent.len()))
            .filter_map(|k| Some(lat(&self.sent[k], &got[k])? - lat(&native_sent[k], &native_got[k])?))
            .collect();
        paired.sort_by(f64::total_cmp);
        let ros_label = "ROS 2 JointState -> command";
        Comparison {
            ros: figures(ros_label, rate, &self.sent, &got),
            native_slot: [
                figures("native, first in period", rate, &only(native_sent, true), native_got),
                figures("native, a slot later", rate, &only(native_sent, false), native_got),
            ],
            ros_slot: [
                figures("ROS 2, first in period", rate, &only(&self.sent, false), &got),
                figures("ROS 2, a slot later", rate, &only(&self.sent, true), &got),
            ],
            paired_median_us: paired.get(paired.len() / 2).copied().unwrap_or(f64::NAN),
            paired: paired.len(),
            agreement,
        }
    }
}

/// The ROS 2 path against the native one in the same closed loop.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Comparison {
    /// The ROS 2 path, all periods.
    pub ros: Figures,
    /// The native path when first in the period, and when a slot later.
    pub native_slot: [Figures; 2],
    /// The ROS 2 path when first in the period, and when a slot later.
    pub ros_slot: [Figures; 2],
    /// Median over the states answered on both paths of ROS latency minus native latency (us).
    pub paired_median_us: f64,
    /// How many states that is.
    pub paired: usize,
    /// The torques compared.
    pub agreement: Agreement,
}

/// A `brace-service --config` file serving the benchmark's two controllers: `bench` (native) and
/// [`ROBOT_ID`] (`protocol = "ros2"`, domain 0, the other ROS 2 defaults), same scenario (an
/// absolute path), method and watchdog.
pub fn service_file(scenario: &Path, method: &str, watchdog_ms: u64) -> String {
    // A JSON string is a TOML basic string (serde_json writes no `\/`).
    let quote = |s: &str| serde_json::to_string(s).expect("strings serialise");
    let scenario = quote(&scenario.display().to_string());
    let method = quote(method);
    format!(
        "[[controller]]\nrobot_id = \"bench\"\nscenario = {scenario}\nmethod = {method}\nwatchdog = {{ timeout_ms = {watchdog_ms} }}\n\n\
         [[controller]]\nrobot_id = \"{ROBOT_ID}\"\nscenario = {scenario}\nmethod = {method}\nwatchdog = {{ timeout_ms = {watchdog_ms} }}\n\
         protocol = \"ros2\"\nros2 = {{ domain_id = 0 }}\n"
    )
}

/// The arrivals whose torques equal the native command's to the same state (bitwise, or within
/// rounding), and the counts.
fn agree(got: &[Option<Instant>], data: &[Option<Vec<f64>>], native: &[Option<Vec<f64>>]) -> (Vec<Option<Instant>>, Agreement) {
    let mut a = Agreement {
        first_loss: (0..got.len()).find(|&k| got[k].is_none() || native.get(k).is_none_or(Option::is_none)),
        ..Agreement::default()
    };
    let kept = got
        .iter()
        .zip(data)
        .enumerate()
        .map(|(k, (g, d))| {
            let (Some(g), Some(d)) = (g, d) else { return None };
            let Some(n) = native.get(k).and_then(Option::as_ref) else {
                a.unmatched += 1;
                return Some(*g);
            };
            let same_len = n.len() == d.len();
            if same_len && n.iter().zip(d).all(|(x, y)| x.to_bits() == y.to_bits()) {
                a.equal += 1;
                return Some(*g);
            }
            if a.first_loss.is_none_or(|f| k < f) {
                a.unequal_before_loss += 1;
            }
            if same_len && n.iter().zip(d).all(|(x, y)| (x - y).abs() <= 1e-9 * x.abs().max(1.0)) {
                a.rounding += 1;
                Some(*g)
            } else {
                a.differ += 1;
                None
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
    fn assign_resyncs_after_a_lost_ros_state() {
        let t0 = Instant::now();
        let ms = |k: u64| Some(t0 + std::time::Duration::from_millis(k));
        let sent: Vec<_> = (0..6).map(ms).collect();
        let native: Vec<_> = (0..6).map(|k| Some(vec![k as f64])).collect();
        // State 2 lost on the way to the ROS controller: its commands 3 and 4 answer states 3 and 4.
        let at = |k: u64| t0 + std::time::Duration::from_micros(k * 1000 + 200);
        let commands = vec![(1, at(0), vec![0.0]), (2, at(1), vec![1.0]), (3, at(3), vec![3.0]), (4, at(4), vec![4.0])];
        let (got, data, resyncs) = assign(&commands, &sent, &native);
        assert_eq!(resyncs, 1);
        assert_eq!(got, vec![Some(at(0)), Some(at(1)), None, Some(at(3)), Some(at(4)), None]);
        assert_eq!(data[4], Some(vec![4.0]));
        // A command cannot answer a state sent after it arrived: no shift to state 3 here.
        let early = vec![(3, at(2), vec![3.0])];
        let (got, _, resyncs) = assign(&early, &sent, &native);
        assert_eq!((resyncs, got[2]), (0, Some(at(2))));
    }

    #[test]
    fn service_file_has_both_controllers() {
        let text = service_file(Path::new("/abs/dir \"x\"/s.toml"), "mke", 5000);
        let s = brace_service::settings::ServiceSettings::parse(&text, Path::new("/tmp/bench.toml")).unwrap();
        let ids: Vec<_> = s.controllers.iter().map(|c| (c.robot_id.as_str(), c.ros2.is_some())).collect();
        assert_eq!(ids, vec![("bench", false), (ROBOT_ID, true)]);
        assert_eq!(s.controllers[1].scenario, PathBuf::from("/abs/dir \"x\"/s.toml"));
        assert_eq!((s.controllers[1].watchdog.timeout_ms, s.controllers[1].ros2.as_ref().unwrap().domain_id), (5000, 0));
    }

    #[test]
    fn agreement_keeps_equal_and_unmatched_and_drops_the_differing() {
        let t = Instant::now();
        let got = vec![Some(t), Some(t), Some(t), None, Some(t)];
        let data = vec![Some(vec![1.0, 2.0]), Some(vec![1.0, 2.5]), Some(vec![3.0]), None, Some(vec![1.0 + 1e-12])];
        let native = vec![Some(vec![1.0, 2.0]), Some(vec![1.0, 2.0]), None, Some(vec![0.0]), Some(vec![1.0])];
        let (kept, a) = agree(&got, &data, &native);
        assert_eq!(kept, vec![Some(t), None, Some(t), None, Some(t)]);
        assert_eq!((a.equal, a.rounding, a.differ, a.unmatched), (1, 1, 1, 1));
        // State 1 differs before the first loss (state 2: no native command).
        assert_eq!((a.first_loss, a.unequal_before_loss), (Some(2), 1));
    }
}
