//! `brace-service bench`: state-to-command latency of the service under a paced, plant-like client,
//! against a bare Zenoh echo measured in the same run with the same session config and payload size.
//!
//! The benchmark starts two child processes of this binary on free loopback ports: the service
//! (one controller; with `--bench-echo-bytes` it also serves a bare echo on its own session,
//! `bench/echo-in/ping` -> `bench/echo-in/pong`) and `brace-service echo` (its own process,
//! `bench/echo/ping` -> `bench/echo/pong`). One client session connects to both. Phases, in this
//! order, in one run:
//! 1. closed loop at `--rate` for `--duration` s: the built-in plant publishes its state, the
//!    service answers, the plant holds the latest command for one period (zero-order hold; a
//!    command not there at the next tick is waited for, at most 50 ms);
//!    latency = command received - state sent (same process, same monotonic clock). A third and
//!    two thirds of a period after each state the same bytes go to the two echoes, which answer
//!    each with a payload of a command's size, so both floors are measured at the same rate, with
//!    the same payload sizes both ways, QoS (priority `RealTime`, express, `Drop`), encoding and
//!    session config (`--zenoh-config` applies to all three sessions), interleaved. The echo in
//!    the service's session shares the service's process, Zenoh runtime and threads: the
//!    overhead above it is what the service's callback adds; the echo in its own process is the
//!    floor of a second, idle process (`--no-session-echo` leaves only this one);
//! 2. rate search: the states of phase 1 replayed open loop at increasing rates for
//!    `--search-duration` s each; the highest rate at which every state got its command.
//!
//! A state counts as lost when no command (or pong) with its sequence number arrived by the end of
//! a 500 ms drain after the last send. The controller step (`Engine::accept`: checks, advance and
//! outputs) is timed three ways for the comparison "overhead above the echo": in this process back
//! to back on the same states, in this process one per period with the thread asleep in between,
//! and inside the service during phase 1 (its status, once a second: the callback time and the
//! step within it). A paced step is slower than a back-to-back one (caches and branch predictors
//! cold after a millisecond of other work, the CPU clock): the paced figure is the honest one.

use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::Scenario;
use brace_service::codec::{attachment, read_attachment, Command, Format, JointState, MAX_PAYLOAD};
use brace_service::engine::Engine;
use brace_service::zconf;
use clap::Args;
use nalgebra::DVector;
use serde::Serialize;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command as Process, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Session, Wait};

/// Arguments of `bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Scenario of the controller under test.
    #[arg(long, default_value = "robots/scenarios/heavy-lift.toml")]
    scenario: PathBuf,
    /// Controller.
    #[arg(long, default_value = "proposed-descent")]
    method: Method,
    /// State rate (Hz) of the echo and closed-loop phases.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Length of the echo and closed-loop phases (s); 60 for the figures, a few for CI.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Rates (Hz) tried by the loss-free search, comma-separated, in order ("" or "none": no search).
    #[arg(long, value_parser = parse_rates, default_value = "1000,2000,5000,10000,20000")]
    search_rates: Rates,
    /// Length of each rate in the search (s).
    #[arg(long, default_value_t = 3.0)]
    search_duration: f64,
    /// Payload encoding of states and commands: zenoh-ext (the hot path) or json.
    #[arg(long, default_value = "zenoh-ext")]
    encoding: String,
    /// Also write the figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// A json5 Zenoh config applied on top of the defaults of all three sessions (service, echo,
    /// client), e.g. controller-service/config/lowlatency.json5; the comparison stays fair.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// The service program to measure (default: this one), for A/B runs of two builds under the
    /// same client and echo.
    #[arg(long)]
    service_exe: Option<PathBuf>,
    /// Do not ask the service for its same-session echo (`--bench-echo-bytes`), e.g. for a
    /// `--service-exe` build without it; the separate echo process stays the only floor.
    #[arg(long)]
    no_session_echo: bool,
}

/// Arguments of `echo`.
#[derive(Args, Debug)]
pub struct EchoArgs {
    /// Listen endpoint(s).
    #[arg(long)]
    listen: Vec<String>,
    /// A json5 Zenoh config on top of the service's default (as `brace-service --zenoh-config`).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Size of each pong payload (bytes); 0: the ping's payload itself. The benchmark sets it to the
    /// size of a command, so that the echo carries what the service carries both ways.
    #[arg(long, default_value_t = 0)]
    reply_bytes: usize,
}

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

fn figures(path: &str, rate: f64, sent: &[Option<Instant>], got: &[Option<Instant>]) -> Figures {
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
    fn from_statuses(statuses: impl Iterator<Item = serde_json::Value>) -> ServiceSide {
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

/// A child process of this binary, killed (SIGTERM by PID, then SIGKILL) when dropped.
struct ChildProcess(Child);

impl ChildProcess {
    fn start(exe: Option<&std::path::Path>, args: &[String], what: &str) -> Result<ChildProcess, String> {
        let exe = match exe {
            Some(path) => path.to_path_buf(),
            None => std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?,
        };
        let mut child = Process::new(exe)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| format!("cannot start {what}: {e}"))?;
        let out = child.stdout.take().expect("piped");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let child = ChildProcess(child);
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(line) if line.starts_with("serving") => return Ok(child),
                Ok(_) => {}
                Err(_) => return Err(format!("{what} did not start within 60 s")),
            }
        }
    }
}

impl Drop for ChildProcess {
    fn drop(&mut self) {
        let _ = Process::new("kill").arg("-TERM").arg(self.0.id().to_string()).status();
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).map(|a| a.port()).map_err(|e| format!("no free port: {e}"))
}

/// Sleeps until `deadline`: the OS sleep for all but the last 200 us, then a yielding spin.
fn pace(deadline: Instant) {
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
            if let Some(Ok((seq, _))) = sample.attachment().map(|a| read_attachment(&a.to_bytes())) {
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

struct Setup {
    scenario: Scenario,
    physical: Vec<usize>,
    names: Vec<String>,
    format: Format,
}

impl Setup {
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
fn publisher(session: &Session, key: &str) -> Result<zenoh::pubsub::Publisher<'static>, String> {
    session
        .declare_publisher(key.to_string())
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|e| format!("publisher {key}: {e}"))
}

/// One echo the closed loop pings: its key prefix, what the figures call it, and its samples.
struct EchoProbe {
    label: &'static str,
    ping: zenoh::pubsub::Publisher<'static>,
    pong: Collector,
    sent: Vec<Option<Instant>>,
    got: Vec<Option<Instant>>,
}

/// Sequence numbers of echo pings start here (far from the states').
const ECHO_BASE: u64 = 1 << 40;

impl EchoProbe {
    fn new(session: &Session, prefix: &str, label: &'static str, count: usize) -> Result<Self, String> {
        let ping = publisher(session, &format!("{prefix}/ping"))?;
        Ok(EchoProbe { label, ping, pong: collector(session, &format!("{prefix}/pong"))?, sent: vec![None; count], got: vec![None; count] })
    }

    fn ping(&mut self, k: usize, bytes: &[u8], format: Format) -> Result<(), String> {
        self.sent[k] = Some(Instant::now());
        self.ping
            .put(bytes.to_vec())
            .encoding(format.encoding())
            .attachment(attachment(ECHO_BASE + k as u64, 0))
            .wait()
            .map_err(|e| e.to_string())
    }

    fn drain(&mut self) {
        drain(&self.pong.1, &mut self.got, ECHO_BASE);
    }

    fn figures(&self, rate: f64) -> Figures {
        figures(self.label, rate, &self.sent, &self.got)
    }
}

/// What [`closed_loop`] measured: the service's figures, each echo's, the states sent (encoded).
type ClosedLoop = (Figures, Vec<Figures>, Vec<Vec<u8>>);

/// The closed loop, with each echo of `echoes` interleaved: with m echoes, echo j is pinged
/// (j + 1) / (m + 1) of a period after each state, with that state's bytes. Returns the service's
/// figures, each echo's and the states sent (encoded).
fn closed_loop(session: &Session, setup: &Setup, rate: f64, count: usize, echoes: &[(&str, &'static str)]) -> Result<ClosedLoop, String> {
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
            if let Ok(c) = Command::decode(fmt, &sample.payload().to_bytes()) {
                let _ = tx.send((c.seq, at, c.effort));
            }
        })
        .wait()
        .map_err(|e| format!("command subscriber: {e}"))?;
    let states_pub = publisher(session, "brace/bench/state")?;
    let mut probes = echoes.iter().map(|&(prefix, label)| EchoProbe::new(session, prefix, label, count)).collect::<Result<Vec<_>, _>>()?;
    let slots = probes.len() as u32 + 1;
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
    let mut newest = 0u64;
    let start = Instant::now() + Duration::from_millis(10);
    // The echoes between state k - 1 and state k: same payload, same rate, same conditions.
    let ping_all = |probes: &mut [EchoProbe], k: usize, bytes: &[u8]| -> Result<(), String> {
        for (j, probe) in probes.iter_mut().enumerate() {
            pace(start + period * k as u32 + period * (j as u32 + 1) / slots);
            probe.ping(k, bytes, format)?;
            if k % 64 == 63 {
                probe.drain();
            }
        }
        Ok(())
    };
    for k in 0..count {
        if k > 0 {
            ping_all(&mut probes, k - 1, &encoded[k - 1])?;
        }
        pace(start + period * k as u32);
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
                slot.get_or_insert(at);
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
        let bytes = setup.state(&plant.q, &plant.qd, k as i64 * period_ns, k as u64).encode(format);
        sent[k] = Some(Instant::now());
        states_pub.put(bytes.clone()).encoding(format.encoding()).wait().map_err(|e| e.to_string())?;
        encoded.push(bytes);
    }
    if let Some(last) = encoded.last() {
        ping_all(&mut probes, count - 1, last)?;
    }
    std::thread::sleep(Duration::from_millis(500));
    while let Ok((seq, at, _)) = rx.try_recv() {
        if let Some(slot) = got.get_mut(seq as usize) {
            slot.get_or_insert(at);
        }
    }
    for p in &mut probes {
        p.drain();
    }
    Ok((figures("service state -> command", rate, &sent, &got), probes.iter().map(|p| p.figures(rate)).collect(), encoded))
}

/// Phase 3: open-loop replay at `rate` (states re-stamped after the last accepted stamp).
fn replay(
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
fn step_time(setup: &Setup, method: Method, states: &[Vec<u8>], period: Option<Duration>, limit: usize) -> Result<(f64, f64), String> {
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

/// The rates of `--search-rates`.
#[derive(Clone, Debug)]
struct Rates(Vec<f64>);

fn parse_rates(text: &str) -> Result<Rates, String> {
    let text = text.trim();
    if text.is_empty() || text == "none" {
        return Ok(Rates(Vec::new()));
    }
    text.split(',')
        .map(|r| r.trim().parse::<f64>().map_err(|e| format!("{r:?} is not a rate in Hz ({e})")))
        .collect::<Result<_, _>>()
        .map(Rates)
}

/// Runs the benchmark.
pub fn run(args: &BenchArgs) -> Result<(), String> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0) {
        return Err(format!("--rate {}: expected 0 < rate <= 100000 Hz", args.rate));
    }
    if !(args.duration > 0.0 && args.duration <= 3600.0 && args.search_duration > 0.0 && args.search_duration <= 600.0) {
        return Err("--duration must be in (0, 3600] s and --search-duration in (0, 600] s".into());
    }
    let format = match args.encoding.as_str() {
        "zenoh-ext" => Format::ZenohExt,
        "json" => Format::Json,
        other => return Err(format!("--encoding {other}: expected zenoh-ext or json")),
    };
    let scenario = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    let model = &scenario.model;
    let physical: Vec<usize> = (0..model.nv()).filter(|&i| !model.joints[i].is_virtual).collect();
    let names = physical.iter().map(|&i| model.joints[i].name.clone()).collect();
    let setup = Setup { scenario, physical, names, format };

    // The size of a command, for the echo's pongs.
    let command_bytes = {
        let mut engine = Engine::new(&setup.scenario.controller_setup(), RuntimeOptions::new(args.method))?;
        let q0 = DVector::from_column_slice(&setup.scenario.q0);
        let first = setup.state(&q0, &DVector::zeros(q0.len()), 0, 0);
        let mut out = Vec::new();
        engine.accept(&first, false).map_err(|e| e.to_string())?.encode_into(format, &mut out);
        out.len()
    };
    let (p_service, p_echo) = (free_port()?, free_port()?);
    let scenario_arg = args.scenario.display().to_string();
    let config_arg: Vec<String> = match &args.zenoh_config {
        Some(path) => vec!["--zenoh-config".into(), path.display().to_string()],
        None => Vec::new(),
    };
    // Watchdog 5 s: longer than the in-process step timing between the phases (the service would
    // otherwise go stale there, harmless but noisy).
    let service_args: Vec<String> = [
        "--scenario",
        &scenario_arg,
        "--method",
        args.method.name(),
        "--robot-id",
        "bench",
        "--watchdog-ms",
        "5000",
        "--listen",
        &format!("tcp/127.0.0.1:{p_service}"),
    ]
    .map(String::from)
    .into_iter()
    .chain(config_arg.iter().cloned())
    .chain(if args.no_session_echo { Vec::new() } else { vec!["--bench-echo-bytes".to_string(), command_bytes.to_string()] })
    .collect();
    let _service = ChildProcess::start(args.service_exe.as_deref(), &service_args, "the service")?;
    let echo_args: Vec<String> =
        ["echo".to_string(), "--listen".into(), format!("tcp/127.0.0.1:{p_echo}"), "--reply-bytes".into(), command_bytes.to_string()]
            .into_iter()
            .chain(config_arg.iter().cloned())
            .collect();
    let _echo = ChildProcess::start(None, &echo_args, "the echo")?;
    let extra = format!("{{ connect: {{ endpoints: [\"tcp/127.0.0.1:{p_service}\", \"tcp/127.0.0.1:{p_echo}\"] }} }}");
    let mut client = zconf::client(p_service, Some(&extra)).map_err(|e| e.to_string())?;
    if let Some(path) = &args.zenoh_config {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        zconf::overlay(&mut client, &text, &path.display().to_string()).map_err(|e| e.to_string())?;
    }
    let session = zenoh::open(client).wait().map_err(|e| format!("client session: {e}"))?;
    // Wait until the service answers.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let replies = session.get("brace/bench/config").timeout(Duration::from_secs(1)).wait().map_err(|e| e.to_string())?;
        if replies.recv().is_ok_and(|r| r.result().is_ok()) {
            break;
        }
        if Instant::now() > deadline {
            return Err("the service did not answer within 20 s".into());
        }
    }

    let count = (args.duration * args.rate).round().max(1.0) as usize;
    println!(
        "brace-service bench: {} {}, {} Hz for {} s, {} payloads; one client session, loopback TCP, child processes",
        setup.scenario.name, args.method, args.rate, args.duration, args.encoding
    );
    // The service's own figures (status, once a second): time in its callback, paced step.
    let (status_tx, status_rx) = mpsc::channel::<serde_json::Value>();
    let status_sub = session
        .declare_subscriber("brace/bench/status")
        .callback(move |sample| {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes()) {
                let _ = status_tx.send(v);
            }
        })
        .wait()
        .map_err(|e| format!("status subscriber: {e}"))?;
    // Phase 2 first produces the states; the echo then sends the same bytes.
    let mut echoes = vec![("bench/echo", "zenoh echo, own process")];
    if !args.no_session_echo {
        echoes.push(("bench/echo-in", "zenoh echo, service's session"));
    }
    let (service, floors, states) = closed_loop(&session, &setup, args.rate, count, &echoes)?;
    let echo = floors[0].clone();
    let session_echo = floors.get(1).cloned();
    drop(status_sub);
    let inside = ServiceSide::from_statuses(status_rx.try_iter());
    let state_bytes = states.first().map_or(0, Vec::len);
    let (step_median, step_p99) = step_time(&setup, args.method, &states, None, usize::MAX)?;
    let (slept_median, slept_p99) = step_time(&setup, args.method, &states, Some(Duration::from_secs_f64(1.0 / args.rate)), 2000)?;
    let mut search = Vec::new();
    let mut stamp0 = (count as i64 + 10) * (1e9 / args.rate).round() as i64;
    let mut seq0 = count as u64 + 10;
    for &rate in &args.search_rates.0 {
        if !(rate > 0.0 && rate <= 100_000.0) {
            return Err(format!("--search-rates: {rate} Hz is outside (0, 100000]"));
        }
        // A reset first: the clock restarts, so the replayed stamps start after nothing.
        let replies = session.get("brace/bench/reset").timeout(Duration::from_secs(5)).wait().map_err(|e| e.to_string())?;
        let _ = replies.recv();
        let n = (args.search_duration * rate).round().max(1.0) as usize;
        let f = replay(&session, &setup, &states, rate, n, stamp0, seq0)?;
        stamp0 += n as i64 * (1e9 / rate).round().max(1.0) as i64 + 1_000_000;
        seq0 += n as u64 + 10;
        let lost = f.lost;
        search.push(f);
        if lost > 0 {
            break;
        }
    }

    println!("latency = answer received (first thing in the receiving callback) - state (or ping) sent (just before the put), one process, one clock");
    println!("{:<28} {:>8} {:>8} {:>6} {:>10} {:>10} {:>10}", "path", "sent", "received", "lost", "median_us", "p99_us", "max_us");
    for f in floors.iter().chain([&service]).chain(search.iter()) {
        let label = if f.path == "service open loop" { format!("{} {} Hz", f.path, f.rate_hz) } else { f.path.clone() };
        println!("{:<28} {:>8} {:>8} {:>6} {:>10.1} {:>10.1} {:>10.1}", label, f.sent, f.received, f.lost, f.median_us, f.p99_us, f.max_us);
    }
    println!("state payload {state_bytes} bytes, command {command_bytes} bytes; the echo answers each ping with {command_bytes} bytes");
    println!("controller step in-process, back to back (Engine::accept): median {step_median:.1} us, p99 {step_p99:.1} us");
    println!(
        "controller step in-process, one per period, asleep in between (2000 steps): median {slept_median:.1} us, p99 {slept_p99:.1} us"
    );
    println!(
        "inside the service, paced (status, {} windows of 1024): callback median {:.1} us (p99 {:.1}), controller step median {:.1} us (p99 {:.1})",
        inside.windows, inside.callback_median_us, inside.callback_p99_us, inside.step_median_us, inside.step_p99_us
    );
    println!(
        "target: median overhead <= controller step + 20 us = {:.1} us with the back-to-back step, {:.1} us with the service's paced step; p99 {:.1} us (target <= 1000 us)",
        step_median + 20.0,
        inside.step_median_us + 20.0,
        service.p99_us
    );
    for f in &floors {
        let over = service.median_us - f.median_us;
        let verdict = |limit: f64| if over <= limit { "met" } else { "missed" };
        println!(
            "overhead above the {}: median {over:.1} us ({} with the back-to-back step, {} with the paced step)",
            f.path,
            verdict(step_median + 20.0),
            verdict(inside.step_median_us + 20.0)
        );
    }
    let best = search.iter().filter(|f| f.lost == 0).map(|f| f.rate_hz).reduce(f64::max);
    let best = best.map_or("none of the rates tried".to_string(), |r| format!("{r} Hz"));
    match search.iter().find(|f| f.lost > 0) {
        Some(f) => println!("highest loss-free rate: {best} ({} Hz lost {} of {})", f.rate_hz, f.lost, f.sent),
        None if !search.is_empty() => println!("highest loss-free rate: {best} (the highest tried)"),
        None => {}
    }
    if let Some(path) = &args.json {
        #[derive(Serialize)]
        struct Out<'a> {
            scenario: &'a str,
            method: &'a str,
            encoding: &'a str,
            state_bytes: usize,
            echo: &'a Figures,
            session_echo: Option<&'a Figures>,
            service: &'a Figures,
            command_bytes: usize,
            step_median_us: f64,
            step_p99_us: f64,
            paced_step_median_us: f64,
            paced_step_p99_us: f64,
            inside: &'a ServiceSide,
            search: &'a [Figures],
        }
        let out = Out {
            scenario: &setup.scenario.name,
            method: args.method.name(),
            encoding: &args.encoding,
            state_bytes,
            echo: &echo,
            session_echo: session_echo.as_ref(),
            service: &service,
            command_bytes,
            step_median_us: step_median,
            step_p99_us: step_p99,
            paced_step_median_us: slept_median,
            paced_step_p99_us: slept_p99,
            inside: &inside,
            search: &search,
        };
        std::fs::write(path, serde_json::to_string_pretty(&out).expect("figures serialise"))
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Err(e) = session.close().wait() {
        tracing::warn!("closing: {e}");
    }
    Ok(())
}

/// A bare Zenoh echo on `session`: `<prefix>/ping` back on `<prefix>/pong`, encoding and
/// attachment unchanged, the payload itself (`reply_bytes` 0) or `reply_bytes` zero bytes, with
/// the service's command QoS (`RealTime`, express, `Drop`). Kept alive by the returned value.
pub struct EchoServer {
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

/// Declares an [`EchoServer`] (the `echo` command's, and the service's `--bench-echo-bytes`).
pub fn declare_echo(session: &Session, prefix: &str, reply_bytes: usize) -> Result<EchoServer, String> {
    if reply_bytes > MAX_PAYLOAD {
        return Err(format!("echo reply size {reply_bytes} bytes: at most {MAX_PAYLOAD}"));
    }
    let pong = publisher(session, &format!("{prefix}/pong"))?;
    let subscriber = session
        .declare_subscriber(format!("{prefix}/ping"))
        .callback(move |sample| {
            // A fresh buffer per pong, as the service hands Zenoh a fresh buffer per command.
            let payload = if reply_bytes == 0 { sample.payload().clone() } else { ZBytes::from(vec![0u8; reply_bytes]) };
            let mut put = pong.put(payload).encoding(sample.encoding().clone());
            if let Some(a) = sample.attachment() {
                put = put.attachment(a.clone());
            }
            let _ = put.wait();
        })
        .wait()
        .map_err(|e| format!("echo subscriber {prefix}/ping: {e}"))?;
    Ok(EchoServer { _subscriber: subscriber })
}

/// Runs the echo: `bench/echo/ping` back on `bench/echo/pong` ([`declare_echo`]).
pub fn echo(args: &EchoArgs) -> Result<(), String> {
    if args.reply_bytes > MAX_PAYLOAD {
        return Err(format!("--reply-bytes {}: at most {MAX_PAYLOAD}", args.reply_bytes));
    }
    let config = zconf::service(args.zenoh_config.as_deref(), &args.listen).map_err(|e| e.to_string())?;
    let session = zenoh::open(config).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
    let _echo = declare_echo(&session, "bench/echo", args.reply_bytes)?;
    println!("serving echo bench/echo/ping -> bench/echo/pong");
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
    rt.block_on(async {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate()).map_err(|e| e.to_string())?;
        let mut int = signal(SignalKind::interrupt()).map_err(|e| e.to_string())?;
        tokio::select! { _ = term.recv() => {}, _ = int.recv() => {} }
        Ok::<(), String>(())
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_rates;

    #[test]
    fn search_rates_parse_lists_none_and_refuse_junk() {
        assert_eq!(parse_rates("1000, 2000,5000").unwrap().0, vec![1000.0, 2000.0, 5000.0]);
        assert!(parse_rates("").unwrap().0.is_empty());
        assert!(parse_rates("none").unwrap().0.is_empty());
        let e = parse_rates("1000,fast").unwrap_err();
        assert!(e.contains("\"fast\""), "{e}");
    }
}
