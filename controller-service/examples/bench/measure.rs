//! The measurements: latency figures, the paced closed loop against the service and the echoes,
//! the open-loop replay of the rate search, and the in-process controller step.

use crate::command;
use crate::ros2::{self, RosProbe};
use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::Scenario;
use brace_service::codec::{attachment, read_attachment, Format, JointState};
use brace_service::engine::Engine;
use nalgebra::DVector;
use serde::Serialize;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Session, Wait};

/// Latency figures of one phase.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Figures {
    /// What was measured.
    pub path: String,
    /// Rate (Hz).
    pub rate_hz: f64,
    /// Samples sent.
    pub sent: usize,
    /// Answers received.
    pub received: usize,
    /// Sent without an answer.
    pub lost: usize,
    /// Median (us).
    pub median_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Largest (us).
    pub max_us: f64,
}

pub fn figures(path: &str, rate: f64, sent: &[Option<Instant>], got: &[Option<Instant>]) -> Figures {
    let mut lat: Vec<f64> = sent
        .iter()
        .zip(got)
        .filter_map(|(s, g)| match (s, g) {
            (Some(s), Some(g)) => Some(g.saturating_duration_since(*s).as_secs_f64() * 1e6),
            _ => None,
        })
        .collect();
    lat.sort_by(f64::total_cmp);
    let n = lat.len();
    let at = |q: f64| if n == 0 { f64::NAN } else { lat[((q * (n - 1) as f64).round() as usize).min(n - 1)] };
    let sent_n = sent.iter().filter(|s| s.is_some()).count();
    Figures {
        path: path.into(),
        rate_hz: rate,
        sent: sent_n,
        received: n,
        lost: sent_n - n,
        median_us: at(0.5),
        p99_us: at(0.99),
        max_us: at(1.0),
    }
}

/// What the service reports about itself during the closed loop (its status, once a second):
/// medians over the status windows of their medians and p99s.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ServiceSide {
    /// Status windows used.
    pub windows: usize,
    /// State arrival in the service's callback to command handed to Zenoh (us).
    pub callback_median_us: f64,
    /// Its p99 (us).
    pub callback_p99_us: f64,
    /// The controller step inside that, paced by the loop (us).
    pub step_median_us: f64,
    /// Its p99 (us).
    pub step_p99_us: f64,
}

impl ServiceSide {
    pub fn from_statuses(statuses: impl Iterator<Item = serde_json::Value>) -> ServiceSide {
        let mut cols: [Vec<f64>; 4] = Default::default();
        let mut windows = 0;
        for v in statuses.filter(|v| v["state"] == "running" && v["latency"]["window"].as_u64().unwrap_or(0) > 0) {
            let get = |a: &str, b: &str| v[a][b].as_f64().unwrap_or(f64::NAN);
            for (col, x) in cols.iter_mut().zip([
                get("latency", "median_us"),
                get("latency", "p99_us"),
                get("step", "median_us"),
                get("step", "p99_us"),
            ]) {
                col.push(x);
            }
            windows += 1;
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let [a, b, c, d] = &mut cols;
        ServiceSide {
            windows,
            callback_median_us: median(a),
            callback_p99_us: median(b),
            step_median_us: median(c),
            step_p99_us: median(d),
        }
    }
}

/// Sleeps until `deadline`: the OS sleep for all but the last 200 us, then a yielding spin.
pub fn pace(deadline: Instant) {
    loop {
        let now = Instant::now();
        if now >= deadline {
            return;
        }
        let left = deadline - now;
        if left > Duration::from_micros(200) {
            std::thread::sleep(left - Duration::from_micros(200));
        } else {
            std::thread::yield_now();
        }
    }
}

/// A subscriber and the (sequence number, receive instant) pairs its callback sends.
type Collector = (zenoh::pubsub::Subscriber<()>, mpsc::Receiver<(u64, Instant)>);

/// Receive instants by sequence number, filled from a Zenoh callback.
fn collector(session: &Session, key: &str) -> Result<Collector, String> {
    let (tx, rx) = mpsc::channel::<(u64, Instant)>();
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |sample| {
            let at = Instant::now();
            if let Some(Ok((seq, _, _))) = sample.attachment().map(|a| read_attachment(&a.to_bytes())) {
                let _ = tx.send((seq, at));
            }
        })
        .wait()
        .map_err(|e| format!("subscriber {key}: {e}"))?;
    Ok((sub, rx))
}

fn drain(rx: &mpsc::Receiver<(u64, Instant)>, got: &mut [Option<Instant>], base: u64) {
    while let Ok((seq, at)) = rx.try_recv() {
        if let Some(slot) = seq.checked_sub(base).and_then(|i| got.get_mut(i as usize)) {
            slot.get_or_insert(at);
        }
    }
}

pub struct Setup {
    /// The scenario of the controller under test (and of the plant).
    pub scenario: Scenario,
    /// Model indices of the physical joints, chain order.
    physical: Vec<usize>,
    /// Their names.
    names: Vec<String>,
    /// Payload encoding of states and commands.
    pub format: Format,
}

impl Setup {
    /// The states' joints are the scenario model's physical ones.
    pub fn new(scenario: Scenario, format: Format) -> Setup {
        let model = &scenario.model;
        let physical: Vec<usize> = (0..model.nv()).filter(|&i| !model.joints[i].is_virtual).collect();
        let names = physical.iter().map(|&i| model.joints[i].name.clone()).collect();
        Setup { scenario, physical, names, format }
    }

    /// The size of the controller's command to the scenario's initial state (bytes): what the
    /// echoes answer each ping with.
    pub fn command_bytes(&self, method: Method) -> Result<usize, String> {
        let mut engine = Engine::new(&self.scenario.controller_setup(), RuntimeOptions::new(method))?;
        let q0 = DVector::from_column_slice(&self.scenario.q0);
        let first = self.state(&q0, &DVector::zeros(q0.len()), 0, 0);
        Ok(command::encoded_len(engine.accept(&first, false).map_err(|e| e.to_string())?, self.format))
    }

    /// The states' joint names (the physical joints, chain order).
    pub fn joint_names(&self) -> &[String] {
        &self.names
    }

    fn state(&self, plant_q: &DVector<f64>, plant_qd: &DVector<f64>, stamp_ns: i64, seq: u64) -> JointState {
        JointState {
            stamp_ns,
            seq,
            name: self.names.clone(),
            position: self.physical.iter().map(|&i| plant_q[i]).collect(),
            velocity: self.physical.iter().map(|&i| plant_qd[i]).collect(),
            wrench: None,
        }
    }
}

/// A publisher with the service's command QoS (`RealTime`, express, `Drop`).
pub fn publisher(session: &Session, key: &str) -> Result<zenoh::pubsub::Publisher<'static>, String> {
    session
        .declare_publisher(key.to_string())
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|e| format!("publisher {key}: {e}"))
}

/// One echo the closed loop pings: its keys, what the figures call it, and whether it gets the
/// state as CDR (as the ROS 2 path does) or in the native encoding.
#[derive(Clone, Debug)]
pub struct Echo {
    /// The key pinged.
    pub ping: String,
    /// The key of the pongs.
    pub pong: String,
    /// The path's name in the figures.
    pub label: &'static str,
    /// The ping carries the state as a CDR JointState, no encoding (else the native state's bytes
    /// and encoding).
    pub cdr: bool,
}

impl Echo {
    /// `<prefix>/ping` -> `<prefix>/pong`, native payloads.
    pub fn at(prefix: &str, label: &'static str) -> Echo {
        Echo { ping: format!("{prefix}/ping"), pong: format!("{prefix}/pong"), label, cdr: false }
    }
}

/// An echo pinged by the closed loop, and its samples.
struct EchoProbe {
    label: &'static str,
    cdr: bool,
    ping: zenoh::pubsub::Publisher<'static>,
    pong: Collector,
    sent: Vec<Option<Instant>>,
    got: Vec<Option<Instant>>,
}

/// Sequence numbers of echo pings start here (far from the states').
const ECHO_BASE: u64 = 1 << 40;

impl EchoProbe {
    fn new(session: &Session, echo: &Echo, count: usize) -> Result<Self, String> {
        let ping = publisher(session, &echo.ping)?;
        Ok(EchoProbe {
            label: echo.label,
            cdr: echo.cdr,
            ping,
            pong: collector(session, &echo.pong)?,
            sent: vec![None; count],
            got: vec![None; count],
        })
    }

    fn ping(&mut self, k: usize, bytes: &[u8], format: Format) -> Result<(), String> {
        let payload = bytes.to_vec();
        // As long as the service's (a Zenoh id is at most 32 hex digits).
        let attachment = attachment(ECHO_BASE + k as u64, 0, "0123456789abcdef0123456789abcdef");
        let put = self.ping.put(payload).attachment(attachment.as_slice());
        let put = if self.cdr { put } else { put.encoding(format.encoding()) };
        self.sent[k] = Some(Instant::now());
        put.wait().map_err(|e| e.to_string())
    }

    fn drain(&mut self) {
        drain(&self.pong.1, &mut self.got, ECHO_BASE);
    }

    fn figures(&self, rate: f64) -> Figures {
        figures(self.label, rate, &self.sent, &self.got)
    }
}

/// What [`closed_loop`] measured.
pub struct ClosedLoop {
    /// The service's figures.
    pub service: Figures,
    /// Each echo's.
    pub floors: Vec<Figures>,
    /// The states sent (encoded).
    pub states: Vec<Vec<u8>>,
    /// When each native state was sent.
    pub sent: Vec<Option<Instant>>,
    /// When its command arrived.
    pub got: Vec<Option<Instant>>,
    /// The native command's torques to each state.
    pub efforts: Vec<Option<Vec<f64>>>,
}

/// Whether the native state goes first (at the tick) in period `k`, the ROS 2 state a quarter of
/// a period later (with three echoes, `1 / slots` in general); else the reverse. Even periods
/// native first, odd ones ROS 2 first: each path has each slot in half the periods.
pub fn native_first(k: usize) -> bool {
    k % 2 == 0
}

/// The closed loop, with `ros` (if given) and the echoes interleaved, the sends of a period evenly
/// spaced: in period k the native state k and (with `ros`) the same state as a CDR JointState take
/// the first two slots, in the order [`native_first`] says, then the echoes take the next one or
/// two slots (two if there are two or more echoes): slot j of period k pings echo (k + j) mod m,
/// so with two echoes both are pinged every period, in alternating order, and with four each is
/// pinged every other period, in each echo slot equally often. An echo gets the same state: the
/// native bytes, or the CDR JointState if it is a CDR echo.
pub fn closed_loop(
    session: &Session,
    setup: &Setup,
    rate: f64,
    count: usize,
    echoes: &[Echo],
    mut ros: Option<&mut RosProbe>,
) -> Result<ClosedLoop, String> {
    let s = &setup.scenario;
    let model = &s.model;
    let n = model.nv();
    let (tx, rx) = mpsc::channel::<(u64, Instant, Vec<f64>)>();
    let format = setup.format;
    let _sub = session
        .declare_subscriber("brace/bench/command")
        .callback(move |sample| {
            let at = Instant::now();
            let fmt = Format::of(Some(sample.encoding())).unwrap_or(format);
            if let Some((seq, effort)) = command::seq_and_effort(fmt, &sample.payload().to_bytes()) {
                let _ = tx.send((seq, at, effort));
            }
        })
        .wait()
        .map_err(|e| format!("command subscriber: {e}"))?;
    let states_pub = publisher(session, "brace/bench/state")?;
    let mut probes = echoes.iter().map(|e| EchoProbe::new(session, e, count)).collect::<Result<Vec<_>, _>>()?;
    let echo_slots = probes.len().min(2);
    let slots = echo_slots as u32 + ros.is_some() as u32 + 1;
    let any_cdr = ros.is_some() || echoes.iter().any(|e| e.cdr);
    std::thread::sleep(Duration::from_millis(300));
    let mut plant =
        Plant::new(&s.plant_model, &s.q0, &vec![0.0; n], s.plant_wrench, s.integrator, s.plant_rate).map_err(|e| e.to_string())?;
    let period_s = 1.0 / rate;
    let period = Duration::from_secs_f64(period_s);
    let period_ns = (1e9 / rate).round() as i64;
    let mut tau = DVector::zeros(n);
    let mut sent = vec![None; count];
    let mut got = vec![None; count];
    let mut encoded: Vec<Vec<u8>> = Vec::with_capacity(count);
    let mut efforts: Vec<Option<Vec<f64>>> = vec![None; count];
    let mut newest = 0u64;
    let start = Instant::now() + Duration::from_millis(10);
    for k in 0..count {
        let tick = start + period * k as u32;
        pace(tick);
        // Zero-order hold of the freshest command. The previous state's command is waited for (at
        // most 50 ms; a late answer only delays this send, which the latency then shows): a plant
        // integrating with stale torques on a stalled machine would diverge, not measure.
        let wait_until = Instant::now() + Duration::from_millis(50);
        loop {
            let answered = k == 0 || got[k - 1].is_some();
            let next =
                if answered { rx.try_recv().ok() } else { rx.recv_timeout(wait_until.saturating_duration_since(Instant::now())).ok() };
            let Some((seq, at, effort)) = next else { break };
            if let Some(slot) = got.get_mut(seq as usize) {
                if slot.is_none() {
                    *slot = Some(at);
                    efforts[seq as usize] = Some(effort.clone());
                }
            }
            if seq >= newest && effort.len() == setup.physical.len() {
                newest = seq;
                for (c, &i) in setup.physical.iter().enumerate() {
                    tau[i] = effort[c];
                }
            }
        }
        if k > 0 {
            plant.advance(&s.plant_model, &tau, period_s).map_err(|e| format!("plant: {e}"))?;
        }
        let state = setup.state(&plant.q, &plant.qd, k as i64 * period_ns, k as u64);
        // Both payloads ready before the first send, so either path's send is the same few
        // microseconds after the tick (or exactly a slot after it).
        let bytes = state.encode(format);
        let cdr = if any_cdr { ros2::joint_state(&state) } else { Vec::new() };
        let send_native = |sent: &mut [Option<Instant>]| -> Result<(), String> {
            let payload = bytes.clone();
            sent[k] = Some(Instant::now());
            states_pub.put(payload).encoding(format.encoding()).wait().map_err(|e| e.to_string())
        };
        match ros.as_deref_mut() {
            Some(r) => {
                if native_first(k) {
                    send_native(&mut sent)?;
                    pace(tick + period / slots);
                    r.ping(k, cdr.clone())?;
                } else {
                    r.ping(k, cdr.clone())?;
                    pace(tick + period / slots);
                    send_native(&mut sent)?;
                }
                if k % 64 == 63 {
                    r.drain();
                }
            }
            None => send_native(&mut sent)?,
        }
        // The echoes in the rest of the period: the same state, same rate, same conditions.
        let first_echo = 1 + ros.is_some() as u32;
        for j in 0..echo_slots {
            let probe = &mut probes[(k + j) % echoes.len()];
            pace(tick + period * (first_echo + j as u32) / slots);
            probe.ping(k, if probe.cdr { &cdr } else { &bytes }, format)?;
        }
        if k % 64 == 63 {
            probes.iter_mut().for_each(EchoProbe::drain);
        }
        encoded.push(bytes);
    }
    std::thread::sleep(Duration::from_millis(500));
    while let Ok((seq, at, effort)) = rx.try_recv() {
        if let Some(slot) = got.get_mut(seq as usize) {
            if slot.is_none() {
                *slot = Some(at);
                efforts[seq as usize] = Some(effort);
            }
        }
    }
    for p in &mut probes {
        p.drain();
    }
    if let Some(r) = ros {
        r.drain();
    }
    Ok(ClosedLoop {
        service: figures("service state -> command", rate, &sent, &got),
        floors: probes.iter().map(|p| p.figures(rate)).collect(),
        states: encoded,
        sent,
        got,
        efforts,
    })
}

/// Phase 3: open-loop replay at `rate` (states re-stamped after the last accepted stamp).
pub fn replay(
    session: &Session,
    setup: &Setup,
    states: &[Vec<u8>],
    rate: f64,
    count: usize,
    stamp0: i64,
    seq0: u64,
) -> Result<Figures, String> {
    let (_sub, rx) = collector(session, "brace/bench/command")?;
    let states_pub = publisher(session, "brace/bench/state")?;
    std::thread::sleep(Duration::from_millis(200));
    let period = Duration::from_secs_f64(1.0 / rate);
    let period_ns = (1e9 / rate).round().max(1.0) as i64;
    let mut sent = vec![None; count];
    let mut got = vec![None; count];
    let mut state = JointState::default();
    let start = Instant::now() + Duration::from_millis(10);
    for k in 0..count {
        pace(start + period * k as u32);
        state.decode_into(setup.format, &states[k % states.len()]).map_err(|e| e.to_string())?;
        state.stamp_ns = stamp0 + k as i64 * period_ns;
        state.seq = seq0 + k as u64;
        let bytes = state.encode(setup.format);
        sent[k] = Some(Instant::now());
        states_pub.put(bytes).encoding(setup.format.encoding()).wait().map_err(|e| e.to_string())?;
        if k % 64 == 0 {
            drain(&rx, &mut got, seq0);
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    drain(&rx, &mut got, seq0);
    Ok(figures("service open loop", rate, &sent, &got))
}

/// In-process controller step (`Engine::accept`) on the same states: median and p99 (us). Back
/// to back when `period` is `None`; else one step per period, the thread asleep in between (as the
/// service's thread waits for the next state), at most `limit` steps.
pub fn step_time(setup: &Setup, method: Method, states: &[Vec<u8>], period: Option<Duration>, limit: usize) -> Result<(f64, f64), String> {
    let mut engine = Engine::new(&setup.scenario.controller_setup(), RuntimeOptions::new(method))?;
    let mut state = JointState::default();
    let mut times = Vec::with_capacity(states.len());
    let start = Instant::now();
    for (k, bytes) in states.iter().take(limit).enumerate() {
        state.decode_into(setup.format, bytes).map_err(|e| e.to_string())?;
        if let Some(p) = period {
            let at = start + p * k as u32;
            std::thread::sleep(at.saturating_duration_since(Instant::now()));
        }
        let t = Instant::now();
        engine.accept(&state, false).map_err(|e| e.to_string())?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    let n = times.len().max(1);
    Ok((times[n / 2], times[((0.99 * (n - 1) as f64).round() as usize).min(times.len() - 1)]))
}
