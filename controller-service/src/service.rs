//! One controller on a Zenoh session: its subscribers, queryables, publishers, liveliness token
//! and the worker thread that owns the controller.
//!
//! Zenoh's callbacks handle each sample or query at once, in the thread Zenoh delivers it on (no hop
//! to another thread: that hop was most of the service's latency above a bare echo). The
//! controller sits behind one mutex, taken by those callbacks and by the controller's timer thread
//! (watchdog, periodic status); it is uncontended except when two inputs arrive at the same moment,
//! which it then serialises. The control step itself (the runtime) takes no lock. Quality of
//! service (docs/protocol.md):
//! commands are published with priority `RealTime`, `express` (no batching) and congestion control
//! `Drop`: a control loop wants the freshest command, never a queue of old ones. Status uses
//! priority `Data` and `Drop`.
//!
//! A ROS 2 controller (`settings.ros2`) takes `sensor_msgs/msg/JointState` on its joint-state
//! topic instead of `state`, and publishes `std_msgs/msg/Float64MultiArray` on its command topic
//! instead of `command`, with rmw_zenoh's attachment, and declares the liveliness tokens of its
//! node, subscription and publisher (docs/ros2.md). Everything else (`step`, `config`, `reset`,
//! `reference`, `wrench`, `status`, `alive`, the watchdog) is the same.

use crate::codec::{attachment, config_change, FieldError, Format, JointState, ReferenceMsg, WrenchMsg};
use crate::engine::runtime::{Causality, RuntimeOptions, Variability, VariableType};
use crate::engine::{Engine, EngineError};
pub use crate::error::StartError;
use crate::keys::Keys;
use crate::ros2::cdr::{encode_commands, JointStatePicker};
use crate::ros2::graph::{self, Entity, NodeTokens};
use crate::ros2::names::{FLOAT64_MULTI_ARRAY, JOINT_STATE};
use crate::ros2::Ros2Wire;
use crate::settings::ControllerSettings;
use crate::status::{now_ns, Counters, LastError, LatencyRing, LatencyStats, State, Status};
use brace_control::scenario::{ControllerSetup, Scenario};
use serde_json::{json, Value};
use std::sync::mpsc::RecvTimeoutError;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// Fastest rate of statuses published on change (one per this interval at most).
const STATUS_MIN_INTERVAL: Duration = Duration::from_millis(20);

/// Messages to a controller's timer thread.
enum TimerMsg {
    /// Look at the deadline again (it moved earlier).
    Wake,
    /// Publish `stopped` and end.
    Stop,
}

enum Event {
    State(Sample, Instant),
    RosState(Sample, Instant),
    Step(Query, Instant),
    Config(Query),
    Reset(Query),
    Reference(Sample),
    Wrench(Sample),
}

/// Node and entity ids of this process's ROS 2 nodes: rmw_zenoh numbers them per session from 0;
/// one counter for the process keeps them unique in each of its sessions.
static NEXT_ROS_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The ROS 2 path of a controller: its names, its JointState reader, its publisher's GID and
/// sequence number.
struct RosPath {
    wire: Ros2Wire,
    picker: JointStatePicker,
    gid: [u8; 16],
    /// The next command's sequence number (rmw_zenoh's start at 1).
    next_seq: i64,
}

/// How a state's answer is encoded.
#[derive(Clone, Copy)]
enum Answer {
    Native(Format),
    Ros2,
}

/// A running controller. Dropping it without [`ControllerService::stop`] also stops it.
pub struct ControllerService {
    /// Its settings.
    pub settings: ControllerSettings,
    /// Its keys.
    pub keys: Keys,
    tx: std::sync::mpsc::Sender<TimerMsg>,
    thread: Option<JoinHandle<()>>,
    /// Its subscribers (a ROS 2 controller's: also the one of its topic's publisher tokens).
    _subscribers: Vec<Subscriber<()>>,
    _queryables: Vec<Queryable<()>>,
}

/// Whether `query` asks for exactly `key`. A queryable is handed every query whose key
/// expression intersects its own (`**`, `brace/*/reset`, ...): the ones that change the
/// controller (step, reset) act only on a query for their own key, so that browsing the key space
/// changes nothing.
fn asks_exactly(query: &Query, key: &str) -> Result<(), FieldError> {
    let asked = query.key_expr().as_str();
    if asked == key {
        Ok(())
    } else {
        Err(FieldError::new(
            "key_expr",
            format!(
                "acts only on a query for exactly '{key}', not on '{}' (nothing was changed)",
                brace_control::limits::excerpt(asked, 80)
            ),
        ))
    }
}

fn reply_error(query: &Query, source: &str, e: &FieldError, seq: Option<u64>) {
    let body = json!({ "error": source, "field": e.field, "message": e.message, "seq": seq, "time_ns": now_ns() });
    if let Err(err) = query.reply_err(body.to_string()).encoding(Encoding::APPLICATION_JSON).wait() {
        tracing::warn!("cannot send an error reply on {}: {err}", query.key_expr());
    }
}

impl ControllerService {
    /// Loads the scenario, builds the controller and declares everything on `session`.
    pub fn start(session: &Session, settings: ControllerSettings) -> Result<ControllerService, StartError> {
        let robot = || settings.robot_id.clone();
        // The controller's part only: the service runs no plant.
        let setup =
            Scenario::load(&settings.scenario).map_err(|source| StartError::Scenario { robot: robot(), source })?.controller_setup();
        let mut options = RuntimeOptions::new(settings.method);
        options.overrides = settings.overrides.clone();
        options.external_reference = settings.external_reference;
        options.external_wrench = settings.external_wrench;
        options.safety.saturate_effort = settings.saturate_effort;
        options.safety.torque_rate_limit = settings.torque_rate_limit;
        let engine = Engine::new(&setup, options).map_err(|message| StartError::Controller { robot: robot(), message })?;
        let keys = Keys::new(&settings.key_prefix);
        let zerr = |what: &'static str, source: zenoh::Error| StartError::Declare { robot: robot(), what, source };
        let wire = match &settings.ros2 {
            Some(r) => Some(r.resolve().map_err(|message| StartError::Controller { robot: robot(), message })?),
            None => None,
        };
        let ros_tokens = wire.as_ref().map(|w| {
            let id = NEXT_ROS_ID.fetch_add(3, std::sync::atomic::Ordering::Relaxed);
            NodeTokens::new(
                w.settings.domain_id,
                &session.zid().to_string(),
                id,
                &w.namespace,
                &w.settings.node_name,
                Entity { topic: &w.joint_states, ty: &JOINT_STATE },
                Entity { topic: &w.commands, ty: &FLOAT64_MULTI_ARRAY },
            )
        });
        let command_key = wire.as_ref().map_or_else(|| keys.command.clone(), |w| w.commands_key.clone());
        let command = session
            .declare_publisher(command_key)
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::RealTime)
            .express(true)
            .wait()
            .map_err(|e| zerr("the command publisher", e))?;
        let status = session
            .declare_publisher(keys.status.clone())
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::Data)
            .wait()
            .map_err(|e| zerr("the status publisher", e))?;
        let mut tokens =
            vec![session.liveliness().declare_token(keys.alive.clone()).wait().map_err(|e| zerr("the liveliness token", e))?];
        if let Some(t) = &ros_tokens {
            for (key, what) in [
                (&t.node, "the ROS 2 node token"),
                (&t.subscription, "the ROS 2 subscription token"),
                (&t.publisher, "the ROS 2 publisher token"),
            ] {
                tokens.push(session.liveliness().declare_token(key.clone()).wait().map_err(|e| zerr(what, e))?);
            }
        }
        let ros = match (&wire, &ros_tokens) {
            (Some(w), Some(t)) => {
                Some(RosPath { wire: w.clone(), picker: JointStatePicker::new(engine.joints()), gid: t.publisher_gid, next_seq: 1 })
            }
            _ => None,
        };
        let (tx, rx) = std::sync::mpsc::channel::<TimerMsg>();
        let worker = Arc::new(Mutex::new(Worker {
            timer: tx.clone(),
            timer_deadline: Instant::now(),
            status: Status {
                robot_id: settings.robot_id.clone(),
                key_prefix: settings.key_prefix.clone(),
                method: settings.method.name().to_string(),
                state: State::Waiting,
                last_error: None,
                last_seq: None,
                last_stamp_ns: None,
                last_accepted_time_ns: None,
                trajectory_time_s: 0.0,
                time_ns: 0,
                watchdog_timeout_ms: settings.watchdog.timeout_ms,
                counters: Counters::default(),
                latency: Default::default(),
                step: Default::default(),
            },
            settings: settings.clone(),
            source: session.zid().to_string().into(),
            setup,
            keys: keys.clone(),
            engine,
            state: JointState::default(),
            command,
            ros,
            tokens,
            buf: Vec::with_capacity(1024),
            latencies: LatencyRing::new(),
            steps: LatencyRing::new(),
            stopped: false,
            last_state_at: None,
            last_status_at: None,
            status_dirty: true,
            status_urgent: false,
            pubsub_armed: false,
        }));

        let on_sample = |wrap: fn(Sample, Instant) -> Event| {
            let worker = worker.clone();
            move |sample: Sample| {
                let at = Instant::now();
                let mut w = lock(&worker);
                if !w.stopped {
                    w.handle(wrap(sample, at));
                    w.after_event();
                }
            }
        };
        let on_query = |wrap: fn(Query, Instant) -> Event| {
            let worker = worker.clone();
            move |query: Query| {
                let at = Instant::now();
                let mut w = lock(&worker);
                if w.stopped {
                    reply_error(&query, "stopped", &FieldError::new("service", "the controller is shutting down"), None);
                } else {
                    w.handle(wrap(query, at));
                    w.after_event();
                }
            }
        };
        let sub = |key: &String, what: &'static str, wrap: fn(Sample, Instant) -> Event| {
            session.declare_subscriber(key.clone()).callback(on_sample(wrap)).wait().map_err(|e| zerr(what, e))
        };
        let states = match &wire {
            // The exact key: a wildcard subscription (to hear other types on the topic) cost about
            // 12 us per state in Zenoh's delivery; publishers of another type are found through
            // the graph instead (below).
            Some(w) => sub(&w.joint_states_key, "the JointState subscriber", Event::RosState)?,
            None => sub(&keys.state, "the state subscriber", Event::State)?,
        };
        let mut subscribers = vec![
            states,
            sub(&keys.reference, "the reference subscriber", |s, _| Event::Reference(s))?,
            sub(&keys.wrench, "the wrench subscriber", |s, _| Event::Wrench(s))?,
        ];
        let queryable = |key: &String, what: &'static str, wrap: fn(Query, Instant) -> Event| {
            session.declare_queryable(key.clone()).callback(on_query(wrap)).wait().map_err(|e| zerr(what, e))
        };
        let queryables = vec![
            queryable(&keys.step, "the step queryable", Event::Step)?,
            queryable(&keys.config, "the config queryable", |q, _| Event::Config(q))?,
            queryable(&keys.reset, "the reset queryable", |q, _| Event::Reset(q))?,
        ];
        // ROS 2 publishers on the joint-state topic with another type or type hash, from their
        // graph tokens (history: the ones already there too).
        if let Some(w) = &wire {
            let worker = worker.clone();
            let wire = w.clone();
            let on_token = move |sample: Sample| {
                if sample.kind() != zenoh::sample::SampleKind::Put {
                    return;
                }
                if let Some(e) = wire.check_publisher_token(sample.key_expr().as_str()) {
                    let mut w = lock(&worker);
                    if !w.stopped {
                        w.refuse("state", &e.field, &e.to_string(), None);
                        w.after_event();
                    }
                }
            };
            subscribers.push(
                session
                    .liveliness()
                    .declare_subscriber(w.publishers_graph.clone())
                    .history(true)
                    .callback(on_token)
                    .wait()
                    .map_err(|e| zerr("the ROS 2 graph subscriber", e))?,
            );
        }
        let timer = worker.clone();
        let thread = std::thread::Builder::new()
            .name(format!("brace-{}", settings.robot_id))
            .spawn(move || run_timer(&timer, &status, rx))
            .map_err(|source| StartError::Thread { robot: robot(), source })?;
        Ok(ControllerService { settings, keys, tx, thread: Some(thread), _subscribers: subscribers, _queryables: queryables })
    }

    /// Publishes status `stopped`, drops the liveliness token, undeclares everything, joins the worker.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self._subscribers.clear();
        self._queryables.clear();
        // The timer thread publishes `stopped` and drops the token.
        let _ = self.tx.send(TimerMsg::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for ControllerService {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn lock(worker: &Mutex<Worker>) -> std::sync::MutexGuard<'_, Worker> {
    worker.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The controller's timer thread: watchdog and status until told to stop. It is the only
/// publisher of the status: a status is taken under the lock (a copy) and serialised and put
/// after the lock is released, so the state callbacks never format or publish a status and wait
/// for the timer only as long as the copy takes.
fn run_timer(worker: &Mutex<Worker>, status_pub: &Publisher<'static>, stop: std::sync::mpsc::Receiver<TimerMsg>) {
    let first = lock(worker).take_status();
    first.publish(status_pub);
    loop {
        let now = Instant::now();
        let deadline = {
            let mut w = lock(worker);
            let d = w.next_deadline(now);
            w.timer_deadline = d;
            d
        };
        match stop.recv_timeout(deadline.saturating_duration_since(now)) {
            Ok(TimerMsg::Stop) | Err(RecvTimeoutError::Disconnected) => break,
            Ok(TimerMsg::Wake) => {}
            Err(RecvTimeoutError::Timeout) => {
                let due = lock(worker).tick();
                if let Some(out) = due {
                    out.publish(status_pub);
                }
            }
        }
    }
    let (last, tokens) = lock(worker).finish();
    last.publish(status_pub);
    for token in tokens {
        if let Err(e) = token.undeclare().wait() {
            tracing::warn!("cannot undeclare a liveliness token: {e}");
        }
    }
}

/// A status taken under the lock, with copies of the latency windows.
struct StatusOut {
    status: Status,
    source: Arc<str>,
    latencies: Vec<u64>,
    steps: Vec<u64>,
}

impl StatusOut {
    /// Statistics, JSON, put (outside the lock).
    fn publish(mut self, publisher: &Publisher<'static>) {
        self.status.latency = LatencyStats::of(&mut self.latencies);
        self.status.step = LatencyStats::of(&mut self.steps);
        let body = serde_json::to_string(&self.status).expect("a status serialises");
        let seq = self.status.last_seq.unwrap_or(0);
        if let Err(e) = publisher
            .put(body)
            .encoding(Encoding::APPLICATION_JSON)
            .attachment(attachment(seq, self.status.time_ns, &self.source).as_slice())
            .wait()
        {
            tracing::warn!("cannot publish status: {e}");
        }
    }
}

struct Worker {
    settings: ControllerSettings,
    /// The id of the session the service publishes on, in every attachment and the config reply.
    source: Arc<str>,
    setup: ControllerSetup,
    keys: Keys,
    engine: Engine,
    state: JointState,
    command: Publisher<'static>,
    /// The ROS 2 path (a ROS 2 controller).
    ros: Option<RosPath>,
    /// `alive`, and a ROS 2 controller's node, subscription and publisher tokens.
    tokens: Vec<LivelinessToken>,
    status: Status,
    buf: Vec<u8>,
    latencies: LatencyRing,
    /// Controller step times of the same answers.
    steps: LatencyRing,
    /// Set once `stopped` is published: later callbacks do nothing.
    stopped: bool,
    /// Wakes the timer thread when its deadline moves earlier.
    timer: std::sync::mpsc::Sender<TimerMsg>,
    /// When the timer thread will look next.
    timer_deadline: Instant,
    /// When the last pub/sub state was accepted (the watchdog's reference).
    last_state_at: Option<Instant>,
    last_status_at: Option<Instant>,
    status_dirty: bool,
    /// Publish the status at once, without the 20 ms spacing (stale, reset).
    status_urgent: bool,
    /// The watchdog watches the pub/sub path only (lock-step `step` queries run on simulated time).
    pubsub_armed: bool,
}

impl Worker {
    /// When the timer must next look: the periodic status, a due on-change status, the watchdog.
    fn next_deadline(&self, now: Instant) -> Instant {
        let period = self.settings.watchdog.status_period();
        let mut deadline = self.last_status_at.map_or(now, |t| t + period);
        if self.status_dirty {
            deadline = deadline.min(self.last_status_at.map_or(now, |t| t + STATUS_MIN_INTERVAL));
        }
        if self.status_urgent {
            deadline = now;
        }
        if let (true, Some(at)) = (self.pubsub_armed && self.status.state != State::Stale, self.last_state_at) {
            deadline = deadline.min(at + self.settings.watchdog.timeout());
        }
        deadline
    }

    /// The watchdog, and the status if one is due (timer thread).
    fn tick(&mut self) -> Option<StatusOut> {
        let now = Instant::now();
        let timeout = self.settings.watchdog.timeout();
        if self.pubsub_armed && self.status.state != State::Stale && self.last_state_at.is_some_and(|t| now >= t + timeout) {
            tracing::warn!(robot = %self.settings.robot_id, "no state for {} ms: stale", timeout.as_millis());
            self.status.state = State::Stale;
            self.status.counters.stale_events += 1;
            self.status_dirty = true;
            self.status_urgent = true;
        }
        let due = self.status_urgent
            || self.last_status_at.is_none_or(|t| now >= t + self.settings.watchdog.status_period())
            || (self.status_dirty && self.last_status_at.is_none_or(|t| now >= t + STATUS_MIN_INTERVAL));
        due.then(|| self.take_status())
    }

    /// The status as it is now, marked published.
    fn take_status(&mut self) -> StatusOut {
        self.status.time_ns = now_ns();
        self.last_status_at = Some(Instant::now());
        self.status_dirty = false;
        self.status_urgent = false;
        StatusOut {
            status: self.status.clone(),
            source: self.source.clone(),
            latencies: self.latencies.values().to_vec(),
            steps: self.steps.values().to_vec(),
        }
    }

    /// After each input (in the Zenoh callback): wakes the timer when it must look earlier than
    /// planned (the watchdog was just armed, or a status is pending). No status work here.
    fn after_event(&mut self) {
        let now = Instant::now();
        if self.next_deadline(now) < self.timer_deadline {
            self.timer_deadline = now;
            let _ = self.timer.send(TimerMsg::Wake);
        }
    }

    /// Status `stopped` (to publish) and the tokens (to drop); later callbacks do nothing.
    fn finish(&mut self) -> (StatusOut, Vec<LivelinessToken>) {
        self.status.state = State::Stopped;
        self.stopped = true;
        tracing::info!(robot = %self.settings.robot_id, "stopped");
        (self.take_status(), std::mem::take(&mut self.tokens))
    }

    fn handle(&mut self, event: Event) {
        match event {
            Event::State(sample, at) => self.on_state(&sample, at),
            Event::RosState(sample, at) => self.on_ros_state(&sample, at),
            Event::Step(query, at) => self.on_step(&query, at),
            Event::Config(query) => self.on_config(&query),
            Event::Reset(query) => self.on_reset(&query),
            Event::Reference(sample) => self.on_reference(&sample),
            Event::Wrench(sample) => self.on_wrench(&sample),
        }
    }

    fn refuse(&mut self, source: &'static str, field: &str, message: &str, seq: Option<u64>) {
        tracing::debug!(robot = %self.settings.robot_id, source, field, message, "refused");
        self.status.last_error = Some(LastError { source, field: field.to_string(), message: message.to_string(), seq, time_ns: now_ns() });
        if self.status.state != State::Stale {
            self.status.state = State::Error;
        }
        self.status_dirty = true;
    }

    fn decode(&mut self, encoding: &Encoding, payload: Option<&ZBytes>) -> Result<Format, FieldError> {
        let format = Format::of(Some(encoding))?;
        let payload = payload.ok_or_else(|| FieldError::new("payload", "a state is required"))?;
        self.state.decode_into(format, &payload.to_bytes())?;
        Ok(format)
    }

    /// The encoded answer, handed to Zenoh without a copy (a `ZBytes` owns its `Vec`); the next
    /// answer is encoded into a fresh buffer of the same capacity (one allocation either way).
    fn take_buf(&mut self) -> ZBytes {
        let capacity = self.buf.capacity();
        ZBytes::from(std::mem::replace(&mut self.buf, Vec::with_capacity(capacity)))
    }

    /// The answer to `self.state`, encoded into `self.buf`.
    fn answer(&mut self, how: Answer, resume: bool) -> Result<(), EngineError> {
        let started = Instant::now();
        let command = self.engine.accept(&self.state, resume)?;
        self.steps.push(started.elapsed().as_nanos() as u64);
        match how {
            Answer::Native(format) => command.encode_into(format, &mut self.buf),
            Answer::Ros2 => encode_commands(&command.outputs.tau, &mut self.buf),
        }
        self.status.last_seq = Some(self.state.seq);
        self.status.last_stamp_ns = Some(self.state.stamp_ns);
        self.status.trajectory_time_s = self.engine.last_time();
        self.status.last_accepted_time_ns = Some(now_ns());
        if self.status.state != State::Running {
            self.status.state = State::Running;
            self.status_dirty = true;
        }
        Ok(())
    }

    fn on_state(&mut self, sample: &Sample, at: Instant) {
        self.status.counters.states_received += 1;
        let result = self.decode(sample.encoding(), Some(sample.payload())).map_err(EngineError::from);
        let seq = match &result {
            Ok(_) => Some(self.state.seq),
            Err(_) => Format::of(Some(sample.encoding())).ok().and_then(|f| JointState::seq_of(f, &sample.payload().to_bytes())),
        };
        let resume = self.status.state == State::Stale;
        let result = result.and_then(|format| self.answer(Answer::Native(format), resume).map(|_| format));
        match result {
            Ok(format) => {
                let payload = self.take_buf();
                let put = self
                    .command
                    .put(payload)
                    .encoding(format.encoding())
                    .attachment(attachment(self.state.seq, self.state.stamp_ns, &self.source).as_slice())
                    .wait();
                if let Err(e) = put {
                    tracing::warn!("cannot publish a command: {e}");
                }
                self.commanded(at);
            }
            Err(e) => {
                self.status.counters.states_rejected += 1;
                self.refuse("state", e.field(), &e.to_string(), seq);
            }
        }
    }

    /// An engine error about the state in the JointState's own terms: `position[k]` and
    /// `velocity[k]` (k in chain order) become the message's entry, `stamp_ns` is `header.stamp`.
    fn in_message_terms(&self, e: EngineError) -> EngineError {
        let EngineError::Input(mut fe) = e else { return e };
        if fe.field == "stamp_ns" {
            fe.field = "header.stamp".into();
        } else if let Some((list, rest)) = fe.field.split_once('[') {
            let k = rest.strip_suffix(']').and_then(|k| k.parse::<usize>().ok());
            let at = k.and_then(|k| self.ros.as_ref()?.picker.message_index(k));
            if let (true, Some(i)) = (list == "position" || list == "velocity", at) {
                fe.field = format!("{list}[{i}]");
            }
        }
        EngineError::Input(fe)
    }

    /// After a command is published for a pub/sub state: counters, latency, the watchdog.
    fn commanded(&mut self, at: Instant) {
        self.status.counters.commands_sent += 1;
        self.latencies.push(at.elapsed().as_nanos() as u64);
        self.last_state_at = Some(Instant::now());
        self.pubsub_armed = true;
    }

    /// A `sensor_msgs/msg/JointState` sample (a ROS 2 controller): the key's type and hash, the
    /// attachment (its sequence number is the state's seq), the CDR payload whatever the sample's
    /// encoding says; the answer is one Float64MultiArray with rmw_zenoh's attachment.
    fn on_ros_state(&mut self, sample: &Sample, at: Instant) {
        self.status.counters.states_received += 1;
        let Some(ros) = self.ros.as_mut() else { return };
        let mut seq = None;
        let state = &mut self.state;
        let decoded = (|| {
            ros.wire.check_state_key(sample.key_expr().as_str())?;
            let attachment = graph::read_attachment(sample.attachment().map(|a| a.to_bytes()).as_deref())?;
            seq = Some(attachment.seq as u64);
            ros.picker.decode_into(&sample.payload().to_bytes(), attachment.seq as u64, state)
        })();
        let resume = self.status.state == State::Stale;
        // The reader's errors name the message's entries already; the engine's are mapped.
        let result =
            decoded.map_err(EngineError::from).and_then(|_| self.answer(Answer::Ros2, resume).map_err(|e| self.in_message_terms(e)));
        match result {
            Ok(()) => {
                let payload = self.take_buf();
                let ros = self.ros.as_mut().expect("a ROS 2 controller");
                let attachment = graph::attachment(ros.next_seq, now_ns(), &ros.gid);
                ros.next_seq += 1;
                if let Err(e) = self.command.put(payload).attachment(&attachment[..]).wait() {
                    tracing::warn!("cannot publish a command: {e}");
                }
                self.commanded(at);
            }
            Err(e) => {
                self.status.counters.states_rejected += 1;
                self.refuse("state", e.field(), &e.to_string(), seq);
            }
        }
    }

    fn on_step(&mut self, query: &Query, at: Instant) {
        if let Err(e) = asks_exactly(query, &self.keys.step) {
            reply_error(query, "step", &e, None);
            return;
        }
        let encoding = query.encoding().cloned().unwrap_or(Encoding::ZENOH_BYTES);
        let result = self.decode(&encoding, query.payload()).map_err(EngineError::from);
        let seq = match (&result, query.payload()) {
            (Ok(_), _) => Some(self.state.seq),
            (Err(_), Some(p)) => Format::of(Some(&encoding)).ok().and_then(|f| JointState::seq_of(f, &p.to_bytes())),
            (Err(_), None) => None,
        };
        let result = result.and_then(|format| self.answer(Answer::Native(format), false).map(|_| format));
        match result {
            Ok(format) => {
                let payload = self.take_buf();
                let reply = query
                    .reply(self.keys.step.clone(), payload)
                    .encoding(format.encoding())
                    .attachment(attachment(self.state.seq, self.state.stamp_ns, &self.source).as_slice())
                    .wait();
                if let Err(e) = reply {
                    tracing::warn!("cannot reply to a step: {e}");
                }
                self.status.counters.steps_answered += 1;
                self.latencies.push(at.elapsed().as_nanos() as u64);
                // Lock-step time is the simulator's: the watchdog does not watch it.
                self.pubsub_armed = false;
            }
            Err(e) => {
                self.status.counters.steps_rejected += 1;
                let fe = match &e {
                    EngineError::Input(fe) => fe.clone(),
                    EngineError::Controller(m) => FieldError::new("controller", m.clone()),
                };
                reply_error(query, "step", &fe, seq);
                self.refuse("step", e.field(), &e.to_string(), seq);
            }
        }
    }

    fn config_json(&self) -> Value {
        let rt = self.engine.runtime();
        let variables: Vec<Value> = rt.variables().iter().map(variable_json).collect();
        let tunables: serde_json::Map<String, Value> = self.engine.tunables().into_iter().map(|(k, v)| (k, json!(v))).collect();
        json!({
            "robot_id": self.settings.robot_id,
            "key_prefix": self.settings.key_prefix,
            "scenario": self.setup.name,
            "scenario_file": self.settings.scenario.display().to_string(),
            "method": self.settings.method.name(),
            "session_id": &*self.source,
            "joints": self.engine.joints(),
            "virtual_joints": rt.virtual_joints(),
            "control_rate_hz": self.setup.control_rate,
            "use_external_reference": self.settings.external_reference,
            "use_measured_wrench": self.settings.external_wrench,
            "safety": { "saturate_effort": self.settings.saturate_effort, "torque_rate_limit": self.settings.torque_rate_limit },
            "watchdog": { "timeout_ms": self.settings.watchdog.timeout_ms, "status_period_ms": self.settings.watchdog.status_period_ms },
            "tunables": tunables,
            "variables": variables,
            "command": crate::command::layout_json(),
            "protocol": if self.ros.is_some() { "ros2" } else { "native" },
            "ros2": self.ros.as_ref().map(|r| {
                let mut j = r.wire.json();
                j["commands"]["joints"] = json!(self.engine.joints());
                // The GID in every command's attachment: a plant can take commands from this publisher only.
                j["commands"]["publisher_gid"] = json!(r.gid.iter().map(|b| format!("{b:02x}")).collect::<String>());
                j
            }),
            "time_ns": now_ns(),
        })
    }

    fn on_config(&mut self, query: &Query) {
        let json_only = |query: &Query| -> Result<(), FieldError> {
            match query.encoding() {
                Some(e) if Format::of(Some(e))? == Format::ZenohExt => {
                    Err(FieldError::new("encoding", "config takes and answers JSON only (application/json)"))
                }
                _ => Ok(()),
            }
        };
        let change = json_only(query).and_then(|_| match query.payload().map(|p| p.to_bytes()) {
            Some(bytes) if !bytes.is_empty() => {
                asks_exactly(query, &self.keys.config)?;
                let changes = config_change(&bytes)?;
                self.engine.set_tunables(&changes).map(|_| true)
            }
            _ => Ok(false),
        });
        match change {
            Ok(changed) => {
                if changed {
                    self.status.counters.config_changes += 1;
                    self.status_dirty = true;
                    tracing::info!(robot = %self.settings.robot_id, "tunables changed");
                }
                let body = self.config_json().to_string();
                let att = attachment(self.status.last_seq.unwrap_or(0), now_ns(), &self.source);
                if let Err(e) =
                    query.reply(self.keys.config.clone(), body).encoding(Encoding::APPLICATION_JSON).attachment(att.as_slice()).wait()
                {
                    tracing::warn!("cannot reply to config: {e}");
                }
            }
            Err(e) => {
                reply_error(query, "config", &e, None);
                self.refuse("config", &e.field.clone(), &e.to_string(), None);
            }
        }
    }

    fn on_reset(&mut self, query: &Query) {
        if let Err(e) = asks_exactly(query, &self.keys.reset) {
            reply_error(query, "reset", &e, None);
            return;
        }
        self.engine.reset();
        self.status.counters.resets += 1;
        self.status.state = State::Waiting;
        self.status.last_seq = None;
        self.status.last_stamp_ns = None;
        self.status.last_accepted_time_ns = None;
        self.status.trajectory_time_s = 0.0;
        self.last_state_at = None;
        self.pubsub_armed = false;
        self.status_dirty = true;
        let body = json!({ "reset": true, "robot_id": self.settings.robot_id, "time_ns": now_ns() }).to_string();
        if let Err(e) = query
            .reply(self.keys.reset.clone(), body)
            .encoding(Encoding::APPLICATION_JSON)
            .attachment(attachment(0, now_ns(), &self.source).as_slice())
            .wait()
        {
            tracing::warn!("cannot reply to reset: {e}");
        }
        tracing::info!(robot = %self.settings.robot_id, "reset");
        // Published by the timer at once (woken by `after_event`).
        self.status_urgent = true;
    }

    fn on_reference(&mut self, sample: &Sample) {
        let r = Format::of(Some(sample.encoding()))
            .and_then(|f| ReferenceMsg::decode(f, &sample.payload().to_bytes()))
            .map_err(EngineError::from)
            .and_then(|msg| self.engine.set_reference(&msg));
        if let Err(e) = r {
            self.refuse("reference", e.field(), &e.to_string(), None);
        }
    }

    fn on_wrench(&mut self, sample: &Sample) {
        let r = Format::of(Some(sample.encoding()))
            .and_then(|f| WrenchMsg::decode(f, &sample.payload().to_bytes()))
            .map_err(EngineError::from)
            .and_then(|msg| {
                if self.settings.external_wrench {
                    self.engine.set_wrench(&msg)
                } else {
                    Err(FieldError::new("wrench", "use_measured_wrench is off for this controller").into())
                }
            });
        if let Err(e) = r {
            self.refuse("wrench", e.field(), &e.to_string(), None);
        }
    }
}

/// One row of the variable table as JSON (for `config` and docs/protocol.md).
pub fn variable_json(v: &crate::engine::runtime::Variable) -> Value {
    json!({
        "name": v.name,
        "value_reference": v.value_reference,
        "causality": match v.causality { Causality::Input => "input", Causality::Output => "output", Causality::Parameter => "parameter" },
        "variability": match v.variability {
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        },
        "type": match v.ty { VariableType::Real => json!("real"), VariableType::Boolean => json!("boolean"), VariableType::Enumeration(items) => json!({ "enumeration": items }) },
        "unit": v.unit,
        "description": v.description,
        "start": v.start,
        "min": v.min,
        "max": v.max,
        "methods": v.methods.iter().map(|m| m.name()).collect::<Vec<_>>(),
    })
}
