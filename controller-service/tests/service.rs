//! The service on loopback: pub/sub, bad input, watchdog, config, reset, shutdown, two services.
//! Each test starts its own service on its own free port and stops it by its PID.

mod common;

use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_service::codec::{read_attachment, Format, JointState, ReferenceMsg, WrenchMsg};
use brace_service::command::Command;
use common::{client, get_json, scenario, step, step_raw, wait_ready, Service};
use serde_json::Value;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

const PREFIX: &str = "brace/sawyer";

fn heavy_lift(extra: &[&str]) -> Service {
    let path = scenario("heavy-lift");
    let mut args = vec!["--scenario", path.to_str().unwrap(), "--method", "proposed-descent", "--robot-id", "sawyer"];
    args.extend_from_slice(extra);
    let args: Vec<String> = args.into_iter().map(String::from).collect();
    Service::start(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The scenario's start state as a message.
fn start_state(name: &str, stamp_ns: i64, seq: u64) -> JointState {
    let s = Scenario::load(scenario(name)).unwrap();
    let m = &s.model;
    let physical: Vec<usize> = (0..m.nv()).filter(|&i| !m.joints[i].is_virtual).collect();
    JointState {
        stamp_ns,
        seq,
        name: physical.iter().map(|&i| m.joints[i].name.clone()).collect(),
        position: physical.iter().map(|&i| s.q0[i]).collect(),
        velocity: vec![0.0; physical.len()],
        wrench: None,
    }
}

/// Collects status samples until `until` holds for one (at most `within`).
fn wait_status(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    within: Duration,
    until: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + within;
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        if let Ok(Some(sample)) = sub.recv_timeout(left) {
            let v: Value = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
            if until(&v) {
                return v;
            }
        }
    }
    panic!("no matching status within {within:?}");
}

fn declare_and_sync(session: &Session, key: &str) -> zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>> {
    let sub = session.declare_subscriber(key.to_string()).wait().unwrap();
    // A round trip after the declaration: the service has seen it when the reply comes back.
    wait_ready(session, key.rsplit_once('/').map_or(PREFIX, |(prefix, _)| prefix));
    sub
}

#[test]
fn pubsub_one_command_per_state_with_matching_seq_in_both_encodings() {
    let service = heavy_lift(&[]);
    let session = client(service.port, None);
    let config = wait_ready(&session, PREFIX);
    let id = config["session_id"].as_str().expect("the config reply names the service's session").to_string();
    let commands = declare_and_sync(&session, &format!("{PREFIX}/command"));
    let publisher = session.declare_publisher(format!("{PREFIX}/state")).wait().unwrap();
    let n = 200u64;
    let base = start_state("heavy-lift", 0, 0);
    let mut received: Vec<(u64, Format, Command)> = Vec::new();
    for k in 0..n {
        let format = if k % 2 == 0 { Format::Json } else { Format::ZenohExt };
        let mut s = base.clone();
        s.stamp_ns = 5_000 + k as i64 * 1_000_000;
        s.seq = 1000 + k;
        s.position[0] += 1e-4 * k as f64;
        publisher.put(s.encode(format)).encoding(format.encoding()).wait().unwrap();
        // Paced like a 1 kHz plant; each command is collected before the next state.
        let sample = commands.recv_timeout(Duration::from_secs(5)).unwrap().expect("a command for every state");
        let f = Format::of(Some(sample.encoding())).unwrap();
        let c = Command::decode(f, &sample.payload().to_bytes()).unwrap();
        let (seq, stamp, source) = read_attachment(&sample.attachment().unwrap().to_bytes()).unwrap();
        assert_eq!((seq, stamp), (c.seq, c.stamp_ns));
        assert_eq!(source, id, "every command names the service's session");
        received.push((k, f, c));
        std::thread::sleep(Duration::from_millis(1));
    }
    // Nothing else arrives.
    assert!(commands.recv_timeout(Duration::from_millis(300)).unwrap().is_none(), "exactly one command per state");
    assert_eq!(received.len() as u64, n);
    for (k, f, c) in &received {
        assert_eq!(c.seq, 1000 + k);
        assert_eq!(c.stamp_ns, 5_000 + *k as i64 * 1_000_000);
        assert_eq!(*f, if k % 2 == 0 { Format::Json } else { Format::ZenohExt }, "the command uses the state's encoding");
        assert_eq!(c.outputs.tau.len(), 7);
        assert!(c.outputs.tau.iter().all(|t| t.is_finite()));
    }
    // The pub/sub answers are the step answers: a fresh run through `step` gives the same torques.
    get_json(&session, &format!("{PREFIX}/reset"), None).unwrap().unwrap();
    for (k, _, c) in received.iter().take(20) {
        let mut s = base.clone();
        s.stamp_ns = 5_000 + *k as i64 * 1_000_000;
        s.seq = 1000 + k;
        s.position[0] += 1e-4 * *k as f64;
        let again = step(&session, PREFIX, &s, Format::ZenohExt).unwrap();
        assert_eq!(again.outputs.tau, c.outputs.tau, "seq {}", c.seq);
    }
    let status = get_status(&session);
    assert_eq!(status["counters"]["commands_sent"], n);
    assert_eq!(status["counters"]["states_rejected"], 0);
}

fn get_status(session: &Session) -> Value {
    let sub = declare_and_sync(session, &format!("{PREFIX}/status"));
    // A status is published on change and every second.
    wait_status(&sub, Duration::from_secs(3), |_| true)
}

#[test]
fn every_bad_input_is_refused_naming_the_field_and_changes_nothing() {
    let service = heavy_lift(&[]);
    let session = client(service.port, None);
    wait_ready(&session, PREFIX);
    let good = |stamp: i64, seq: u64| {
        let mut s = start_state("heavy-lift", stamp, seq);
        s.velocity[1] = 0.05 * seq as f64;
        s
    };
    let first = step(&session, PREFIX, &good(1_000_000, 1), Format::Json).unwrap();

    let json = |s: &JointState| s.encode(Format::Json);
    let zext = |s: &JointState| s.encode(Format::ZenohExt);
    let with = |f: &dyn Fn(&mut JointState)| {
        let mut s = good(2_000_000, 2);
        f(&mut s);
        s
    };
    let cases: Vec<(&str, Vec<u8>, Encoding, &str)> = vec![
        ("malformed JSON", b"{\"stamp_ns\": 1,".to_vec(), Encoding::APPLICATION_JSON, "payload"),
        (
            "missing field",
            br#"{"stamp_ns": 2000000, "name": [], "position": [], "velocity": []}"#.to_vec(),
            Encoding::APPLICATION_JSON,
            "seq",
        ),
        (
            "unknown field",
            String::from_utf8(json(&good(2_000_000, 2))).unwrap().replacen('{', "{\"effort\": [], ", 1).into_bytes(),
            Encoding::APPLICATION_JSON,
            "effort",
        ),
        (
            "wrong joint count",
            json(&with(&|s| {
                s.name.pop();
                s.position.pop();
                s.velocity.pop();
            })),
            Encoding::APPLICATION_JSON,
            "name",
        ),
        ("unknown joint", json(&with(&|s| s.name[2] = "elbow".into())), Encoding::APPLICATION_JSON, "name[2]"),
        ("duplicate joint", json(&with(&|s| s.name[3] = s.name[0].clone())), Encoding::APPLICATION_JSON, "name[3]"),
        (
            "position count",
            json(&with(&|s| {
                s.position.pop();
            })),
            Encoding::APPLICATION_JSON,
            "position",
        ),
        ("NaN position", zext(&with(&|s| s.position[4] = f64::NAN)), Encoding::ZENOH_SERIALIZED, "position[4]"),
        ("Inf velocity", zext(&with(&|s| s.velocity[6] = f64::INFINITY)), Encoding::ZENOH_SERIALIZED, "velocity[6]"),
        (
            "JSON number out of range",
            String::from_utf8(json(&good(2_000_000, 2))).unwrap().replacen("\"velocity\":[", "\"velocity\":[1e999,", 1).into_bytes(),
            Encoding::APPLICATION_JSON,
            "payload",
        ),
        ("truncated zenoh-ext", zext(&good(2_000_000, 2))[..40].to_vec(), Encoding::ZENOH_SERIALIZED, "name[2]"),
        ("trailing bytes", [zext(&good(2_000_000, 2)), vec![0]].concat(), Encoding::ZENOH_SERIALIZED, "payload"),
        (
            "huge length",
            {
                let mut b = zext(&good(2_000_000, 2))[..16].to_vec();
                b.extend_from_slice(&[0xff, 0xff, 0xff, 0xff, 0x0f]);
                b
            },
            Encoding::ZENOH_SERIALIZED,
            "name",
        ),
        ("oversize payload", vec![b' '; 70_000], Encoding::APPLICATION_JSON, "payload"),
        ("unsupported encoding", json(&good(2_000_000, 2)), Encoding::IMAGE_PNG, "encoding"),
        ("stamp equal to the last", json(&good(1_000_000, 2)), Encoding::APPLICATION_JSON, "stamp_ns"),
        ("stamp older than the last", json(&good(999_999, 2)), Encoding::APPLICATION_JSON, "stamp_ns"),
        ("wrench while use_measured_wrench is off", json(&with(&|s| s.wrench = Some(vec![0.0; 6]))), Encoding::APPLICATION_JSON, "wrench"),
        ("wrench of 5", json(&with(&|s| s.wrench = Some(vec![0.0; 5]))), Encoding::APPLICATION_JSON, "wrench"),
    ];
    let status_sub = declare_and_sync(&session, &format!("{PREFIX}/status"));
    let commands = declare_and_sync(&session, &format!("{PREFIX}/command"));
    let publisher = session.declare_publisher(format!("{PREFIX}/state")).wait().unwrap();
    for (what, bytes, encoding, field) in &cases {
        // Through step: an error reply naming the field.
        let e = step_raw(&session, PREFIX, bytes.clone(), encoding.clone()).expect_err(what);
        assert_eq!(e["field"], *field, "{what}: {e}");
        // The refused state's seq whenever it can be read from the payload at all.
        let unreadable = ["malformed JSON", "missing field", "oversize payload", "unsupported encoding"];
        let seq = if unreadable.contains(what) { Value::Null } else { Value::from(2) };
        assert_eq!(e["seq"], seq, "{what}: {e}");
        assert_eq!(e["error"], "step", "{what}: {e}");
        assert!(e["message"].as_str().unwrap().len() > 5, "{what}: {e}");
        // Through pub/sub: no command, a status naming the field.
        publisher.put(bytes.clone()).encoding(encoding.clone()).wait().unwrap();
        let st = wait_status(&status_sub, Duration::from_secs(3), |v| {
            v["last_error"]["source"] == "state" && v["last_error"]["field"] == *field && v["state"] == "error"
        });
        assert!(
            st["last_error"]["message"].as_str().unwrap().contains(field.trim_end_matches(|c: char| !c.is_alphabetic())),
            "{what}: {st}"
        );
    }
    assert!(commands.recv_timeout(Duration::from_millis(200)).unwrap().is_none(), "no command for a refused state");
    // A step without payload.
    let replies = session.get(format!("{PREFIX}/step")).timeout(Duration::from_secs(5)).wait().unwrap();
    let e = replies.recv().unwrap();
    let body: Value = serde_json::from_slice(&e.result().unwrap_err().payload().to_bytes()).unwrap();
    assert_eq!(body["field"], "payload");

    // The controller is unchanged: the next valid state gets what a fresh run gives it.
    let second = step(&session, PREFIX, &good(2_000_000, 2), Format::Json).unwrap();
    get_json(&session, &format!("{PREFIX}/reset"), None).unwrap().unwrap();
    assert_eq!(step(&session, PREFIX, &good(1_000_000, 1), Format::Json).unwrap().outputs.tau, first.outputs.tau);
    assert_eq!(step(&session, PREFIX, &good(2_000_000, 2), Format::Json).unwrap().outputs.tau, second.outputs.tau);
    let st = wait_status(&status_sub, Duration::from_secs(3), |v| v["state"] == "running");
    assert!(st["counters"]["states_rejected"].as_u64().unwrap() >= cases.len() as u64);
}

#[test]
fn config_get_and_atomic_validated_set() {
    let service = heavy_lift(&[]);
    let session = client(service.port, None);
    let config = wait_ready(&session, PREFIX);
    assert_eq!(config["method"], "proposed-descent");
    assert_eq!(config["joints"].as_array().unwrap().len(), 7);
    assert_eq!(config["tunables"]["kp.x"], 400.0);
    assert!(config["variables"].as_array().unwrap().iter().any(|v| v["name"] == "null_space_gain"));
    let key = format!("{PREFIX}/config");
    let set = |body: &str| get_json(&session, &key, Some(body)).unwrap();

    let changed = set(r#"{"set": {"kp.x": 300.0, "null_space_gain": 2.5}}"#).unwrap();
    assert_eq!(changed["tunables"]["kp.x"], 300.0);
    assert_eq!(changed["tunables"]["null_space_gain"], 2.5);
    assert_eq!(get_json(&session, &key, None).unwrap().unwrap()["tunables"]["kp.x"], 300.0);

    for (body, field) in [
        (r#"{"set": {"kp.y": 100.0, "kp.z": -1.0}}"#, "set.kp.z"),
        (r#"{"set": {"kp.y": 100.0, "gain": 1.0}}"#, "set.gain"),
        (r#"{"set": {"kp.y": 100.0, "beta": 2.0}}"#, "set.beta"),
        (r#"{"set": {}}"#, "set"),
        (r#"{"set": {"kp.x": -1.0, "kp.x": 450.0}}"#, "set.kp.x"),
        (r#"{"sett": {"kp.y": 1.0}}"#, "sett"),
        (r#"{"set": {"kp.y": "fast"}}"#, "payload"),
        ("{", "payload"),
    ] {
        let e = set(body).expect_err(body);
        assert_eq!(e["field"], field, "{body}: {e}");
        assert_eq!(e["error"], "config");
    }
    // Nothing of a refused change was applied.
    let now = get_json(&session, &key, None).unwrap().unwrap();
    assert_eq!(now["tunables"]["kp.y"], 400.0);
    assert_eq!(now["tunables"]["kp.x"], 300.0);

    // A tunable change changes the torque.
    let s0 = start_state("heavy-lift", 10, 0);
    let mut s1 = s0.clone();
    s1.stamp_ns = 1_000_010;
    s1.position[0] += 0.01;
    step(&session, PREFIX, &s0, Format::Json).unwrap();
    let a = step(&session, PREFIX, &s1, Format::Json).unwrap();
    get_json(&session, &format!("{PREFIX}/reset"), None).unwrap().unwrap();
    set(r#"{"set": {"kp.x": 600.0}}"#).unwrap();
    step(&session, PREFIX, &s0, Format::Json).unwrap();
    let b = step(&session, PREFIX, &s1, Format::Json).unwrap();
    assert!(a.outputs.tau.iter().zip(&b.outputs.tau).any(|(x, y)| (x - y).abs() > 1e-6), "kp.x acts");
}

#[test]
fn reset_restarts_the_clock_forgets_the_stamp_and_keeps_tunables() {
    let service = heavy_lift(&[]);
    let session = client(service.port, None);
    wait_ready(&session, PREFIX);
    get_json(&session, &format!("{PREFIX}/config"), Some(r#"{"set": {"kd.z": 35.0}}"#)).unwrap().unwrap();
    let run = |origin: i64| -> Vec<Command> {
        (0..30)
            .map(|k| {
                let mut s = start_state("heavy-lift", origin + k * 1_000_000, k as u64);
                s.velocity[3] = 0.01 * k as f64;
                step(&session, PREFIX, &s, Format::ZenohExt).unwrap()
            })
            .collect()
    };
    let a = run(5_000_000_000);
    let reply = get_json(&session, &format!("{PREFIX}/reset"), None).unwrap().unwrap();
    assert_eq!(reply["reset"], true);
    // An earlier stamp is accepted after a reset: the clock starts again at the next state.
    let b = run(1_000);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.outputs.tau, y.outputs.tau, "same torques from the restarted clock and forgotten memory");
    }
    let config = get_json(&session, &format!("{PREFIX}/config"), None).unwrap().unwrap();
    assert_eq!(config["tunables"]["kd.z"], 35.0, "tunables survive a reset");
}

#[test]
fn virtual_joints_go_back_to_their_start_on_reset() {
    let path = scenario("blasting-b");
    let service = Service::start(&["--scenario", path.to_str().unwrap(), "--method", "proposed", "--robot-id", "arm"]);
    let session = client(service.port, None);
    let config = wait_ready(&session, "brace/arm");
    assert_eq!(config["virtual_joints"].as_array().unwrap().len(), 3);
    let run = || -> Vec<Command> {
        (0..40)
            .map(|k| {
                let mut s = start_state("blasting-b", k * 1_000_000, k as u64);
                s.velocity[0] = 0.02;
                step(&session, "brace/arm", &s, Format::Json).unwrap()
            })
            .collect()
    };
    let a = run();
    assert_ne!(a[0].outputs.q_virtual, a[39].outputs.q_virtual, "the virtual joints move");
    get_json(&session, "brace/arm/reset", None).unwrap().unwrap();
    let b = run();
    assert_eq!(a[0].outputs.q_virtual, b[0].outputs.q_virtual);
    assert_eq!(a[39].outputs.q_virtual, b[39].outputs.q_virtual);
    assert_eq!(a[39].outputs.tau, b[39].outputs.tau);
}

/// `qd_virtual` of the command is the runtime's own virtual-joint velocity, in both encodings: a
/// runtime stepped here with the same states gives the same values (1e-12), JSON and zenoh-ext
/// carry the same numbers, and they are not the backward difference of `q_virtual`.
#[test]
fn command_carries_the_runtime_virtual_velocities_in_both_encodings() {
    use brace_control::runtime::{Runtime, RuntimeOptions};
    let path = scenario("blasting-b");
    let service = Service::start(&["--scenario", path.to_str().unwrap(), "--method", "proposed", "--robot-id", "arm"]);
    let session = client(service.port, None);
    wait_ready(&session, "brace/arm");
    let states: Vec<JointState> = (0..60)
        .map(|k| {
            let mut s = start_state("blasting-b", k * 1_000_000, k as u64);
            s.velocity[0] = 0.02;
            s.velocity[2] = -0.01 * (k as f64 * 0.1).sin();
            s
        })
        .collect();
    let run = |format: Format| -> Vec<Command> { states.iter().map(|s| step(&session, "brace/arm", s, format).unwrap()).collect() };
    let json = run(Format::Json);
    get_json(&session, "brace/arm/reset", None).unwrap().unwrap();
    let zext = run(Format::ZenohExt);
    let mut rt = Runtime::new(&Scenario::load(&path).unwrap().controller_setup(), RuntimeOptions::new(Method::Proposed)).unwrap();
    let (mut largest_gap, mut largest_velocity) = (0.0f64, 0.0f64);
    let mut previous: Option<f64> = None;
    for (k, s) in states.iter().enumerate() {
        let time = (s.stamp_ns - states[0].stamp_ns) as f64 * 1e-9;
        let out = rt.step(previous, time, &s.position, &s.velocity, None).unwrap().clone();
        assert_eq!(out.qd_virtual, rt.virtual_state().qd);
        for (format, c) in [("JSON", &json[k]), ("zenoh-ext", &zext[k])] {
            assert_eq!(c.outputs.qd_virtual.len(), 3, "{format} step {k}");
            for v in 0..3 {
                assert!(
                    (c.outputs.qd_virtual[v] - out.qd_virtual[v]).abs() <= 1e-12,
                    "{format} step {k} joint {v}: {} vs the runtime's {}",
                    c.outputs.qd_virtual[v],
                    out.qd_virtual[v]
                );
                assert!((c.outputs.q_virtual[v] - out.q_virtual[v]).abs() <= 1e-12, "{format} step {k} joint {v}: q_virtual");
            }
        }
        assert_eq!(json[k].outputs.qd_virtual, zext[k].outputs.qd_virtual, "step {k}: the two encodings carry the same numbers");
        if k > 0 {
            let dt = time - previous.unwrap();
            for v in 0..3 {
                largest_gap = largest_gap
                    .max((zext[k].outputs.qd_virtual[v] - (zext[k].outputs.q_virtual[v] - zext[k - 1].outputs.q_virtual[v]) / dt).abs());
                largest_velocity = largest_velocity.max(zext[k].outputs.qd_virtual[v].abs());
            }
        }
        previous = Some(time);
    }
    assert!(largest_velocity > 1e-3, "the virtual joints move ({largest_velocity:e} rad/s)");
    assert!(largest_gap > 1e-7, "qd_virtual is not the backward difference of q_virtual ({largest_gap:e})");
}

#[test]
fn watchdog_goes_stale_publishes_nothing_and_resumes() {
    let service = heavy_lift(&["--watchdog-ms", "50"]);
    let session = client(service.port, None);
    wait_ready(&session, PREFIX);
    let status = declare_and_sync(&session, &format!("{PREFIX}/status"));
    let commands = declare_and_sync(&session, &format!("{PREFIX}/command"));
    let publisher = session.declare_publisher(format!("{PREFIX}/state")).wait().unwrap();
    let period = 1_000_000i64;
    // When the last state was put: the service accepts it later, so its stale status (50 ms after
    // accepting) cannot arrive sooner than 50 ms after this, however late the command reached us.
    let mut last_sent = None;
    for k in 0..20 {
        last_sent = Some(Instant::now());
        publisher
            .put(start_state("heavy-lift", k * period, k as u64).encode(Format::Json))
            .encoding(Encoding::APPLICATION_JSON)
            .wait()
            .unwrap();
        commands.recv_timeout(Duration::from_secs(5)).unwrap().expect("command");
        std::thread::sleep(Duration::from_millis(1));
    }
    let stale = wait_status(&status, Duration::from_secs(3), |v| v["state"] == "stale");
    assert!(last_sent.expect("states were sent").elapsed() >= Duration::from_millis(40));
    assert_eq!(stale["counters"]["stale_events"], 1);
    assert_eq!(stale["last_seq"], 19);
    // The service's own clock: from accepting the last state to publishing `stale`.
    let after_ms = (stale["time_ns"].as_i64().unwrap() - stale["last_accepted_time_ns"].as_i64().unwrap()) as f64 * 1e-6;
    eprintln!("stale published {after_ms:.3} ms after the last accepted state (timeout 50 ms, control period 1 ms)");
    assert!(after_ms >= 50.0, "stale only after the timeout ({after_ms} ms)");
    // Two control periods (2 ms) is the target; a loaded 2-core CI machine gets a wide margin.
    assert!(after_ms < 50.0 + 25.0, "stale {after_ms} ms after the last state");
    assert!(commands.recv_timeout(Duration::from_millis(100)).unwrap().is_none(), "nothing published while stale");
    // Resume: the next valid state gets a command; the trajectory continues one period after the
    // last accepted state (the gap is not counted).
    std::thread::sleep(Duration::from_millis(200));
    publisher.put(start_state("heavy-lift", 2_000 * period, 20).encode(Format::Json)).encoding(Encoding::APPLICATION_JSON).wait().unwrap();
    let c = commands.recv_timeout(Duration::from_secs(5)).unwrap().expect("a command on resume");
    let c = Command::decode(Format::Json, &c.payload().to_bytes()).unwrap();
    assert_eq!(c.seq, 20);
    let running = wait_status(&status, Duration::from_secs(3), |v| v["state"] == "running");
    let t = running["trajectory_time_s"].as_f64().unwrap();
    assert!((t - 0.020).abs() < 1e-12, "trajectory time after resume {t}");
}

#[test]
fn sigterm_and_sigint_stop_cleanly() {
    for signal in ["TERM", "INT"] {
        let mut service = heavy_lift(&[]);
        let session = client(service.port, None);
        wait_ready(&session, PREFIX);
        let alive = session.liveliness().declare_subscriber(format!("{PREFIX}/alive")).history(true).wait().unwrap();
        let first = alive.recv_timeout(Duration::from_secs(5)).unwrap().expect("the token is alive");
        assert_eq!(first.kind(), SampleKind::Put);
        let status = declare_and_sync(&session, &format!("{PREFIX}/status"));
        let exit = service.signal_and_wait(signal);
        assert_eq!(exit.code(), Some(0), "SIG{signal}: exit code 0");
        wait_status(&status, Duration::from_secs(3), |v| v["state"] == "stopped");
        let gone = alive.recv_timeout(Duration::from_secs(5)).unwrap().expect("the token goes");
        assert_eq!(gone.kind(), SampleKind::Delete);
    }
}

#[test]
fn a_signal_right_after_the_serving_line_stops_cleanly() {
    // The handlers are installed before anything is served: SIGTERM the moment `serving` is
    // read (no session, no wait) ends with exit code 0 and `stopped`, every time.
    for round in 0..8 {
        let mut service = heavy_lift(&[]);
        let exit = service.signal_and_wait(if round % 2 == 0 { "TERM" } else { "INT" });
        assert_eq!(exit.code(), Some(0), "round {round}: {exit:?}");
        let mut lines = Vec::new();
        while let Ok(line) = service.stdout.recv_timeout(Duration::from_secs(2)) {
            lines.push(line);
        }
        assert!(lines.iter().any(|l| l == "stopped"), "round {round}: {lines:?}");
    }
}

#[test]
fn two_services_two_robots_one_client() {
    let path_a = scenario("heavy-lift");
    let path_b = scenario("blasting-a");
    let a = Service::start(&["--scenario", path_a.to_str().unwrap(), "--method", "proposed-descent", "--robot-id", "sawyer"]);
    // The second service joins the first one's network.
    let dir = brace_testkit::TempDir::new("service-two");
    let zconf = dir.join("b.json5");
    std::fs::write(&zconf, format!("{{ connect: {{ endpoints: [\"tcp/127.0.0.1:{}\"] }} }}", a.port)).unwrap();
    let b = Service::start(&[
        "--scenario",
        path_b.to_str().unwrap(),
        "--method",
        "mke-damped",
        "--robot-id",
        "blaster",
        "--zenoh-config",
        zconf.to_str().unwrap(),
    ]);
    let session = zenoh::open(
        brace_service::zconf::client(
            a.port,
            Some(&format!("{{ connect: {{ endpoints: [\"tcp/127.0.0.1:{}\", \"tcp/127.0.0.1:{}\"] }} }}", a.port, b.port)),
        )
        .unwrap(),
    )
    .wait()
    .unwrap();
    assert_eq!(wait_ready(&session, "brace/sawyer")["method"], "proposed-descent");
    assert_eq!(wait_ready(&session, "brace/blaster")["method"], "mke-damped");
    for k in 0..10 {
        let ca = step(&session, "brace/sawyer", &start_state("heavy-lift", k * 1_000_000, k as u64), Format::ZenohExt).unwrap();
        let cb = step(&session, "brace/blaster", &start_state("blasting-a", k * 1_000_000, k as u64), Format::Json).unwrap();
        assert_eq!(ca.outputs.tau.len(), 7);
        assert_eq!(cb.outputs.tau.len(), 6);
        assert_eq!(cb.outputs.q_virtual.len(), 3);
    }
    // A wildcard query reaches both.
    let replies = session.get("brace/*/config").timeout(Duration::from_secs(5)).wait().unwrap();
    let mut robots: Vec<String> = Vec::new();
    while let Ok(r) = replies.recv() {
        let v: Value = serde_json::from_slice(&r.result().unwrap().payload().to_bytes()).unwrap();
        robots.push(v["robot_id"].as_str().unwrap().to_string());
    }
    robots.sort();
    assert_eq!(robots, ["blaster", "sawyer"]);
    let _ = Method::ALL;
}

#[test]
fn config_file_serves_several_controllers() {
    let dir = brace_testkit::TempDir::new("service-cfg");
    let file = dir.join("service.toml");
    std::fs::write(
        &file,
        format!(
            r#"
[[controller]]
robot_id = "sawyer"
scenario = "{}"
method = "mke"
overrides = {{ "kp.x" = 250.0 }}
watchdog = {{ timeout_ms = 40 }}

[[controller]]
robot_id = "blaster"
scenario = "{}"
method = "proposed"
key_prefix = "lab/cell2/blaster"
"#,
            scenario("heavy-lift").display(),
            scenario("blasting-b").display()
        ),
    )
    .unwrap();
    let service = Service::start(&["--config", file.to_str().unwrap()]);
    assert!(service.serving.contains("robots=sawyer,blaster"), "{}", service.serving);
    assert!(service.serving.contains("lab/cell2/blaster"), "{}", service.serving);
    let session = client(service.port, None);
    let a = wait_ready(&session, "brace/sawyer");
    assert_eq!(a["tunables"]["kp.x"], 250.0);
    assert_eq!(a["watchdog"]["timeout_ms"], 40);
    let b = wait_ready(&session, "lab/cell2/blaster");
    assert_eq!(b["method"], "proposed");
    assert!(step(&session, "lab/cell2/blaster", &start_state("blasting-b", 0, 0), Format::Json).is_ok());
}

#[test]
fn external_reference_and_measured_wrench_when_switched_on_refused_when_off() {
    let dir = brace_testkit::TempDir::new("service-ref");
    let file = dir.join("service.toml");
    let path = scenario("heavy-lift");
    std::fs::write(
        &file,
        format!(
            "[[controller]]\nrobot_id = \"on\"\nscenario = \"{p}\"\nmethod = \"mke-damped\"\nuse_external_reference = true\nuse_measured_wrench = true\n\n\
             [[controller]]\nrobot_id = \"off\"\nscenario = \"{p}\"\nmethod = \"mke-damped\"\n",
            p = path.display()
        ),
    )
    .unwrap();
    let service = Service::start(&["--config", file.to_str().unwrap()]);
    let session = client(service.port, None);
    let config = wait_ready(&session, "brace/on");
    assert_eq!(config["use_external_reference"], true);
    wait_ready(&session, "brace/off");
    let s = Scenario::load(&path).unwrap();
    let start = s.trajectory.sample(0.0);
    let quaternion = brace_control::runtime::rotation_to_quaternion(&start.rotation);
    let put = |key: &str, body: Value| session.put(key, body.to_string()).encoding(Encoding::APPLICATION_JSON).wait().unwrap();
    let state = |k: i64| start_state("heavy-lift", k * 1_000_000, k as u64);

    // Target 0.1 m beside the start pose: the position error is 0.1 m.
    put(
        "brace/on/reference",
        serde_json::json!({"stamp_ns": 1, "position": [start.position.x + 0.1, start.position.y, start.position.z], "quaternion": quaternion}),
    );
    let full = step(&session, "brace/on", &state(0), Format::Json).unwrap();
    assert!((full.outputs.position_error - 0.1).abs() < 1e-9, "position error {}", full.outputs.position_error);
    assert!(full.outputs.tau_external.iter().any(|t| t.abs() > 1.0), "the scenario's 60 N at first: {:?}", full.outputs.tau_external);
    // A measured zero wrench: tau_R vanishes.
    put("brace/on/wrench", serde_json::json!({"stamp_ns": 1, "force": [0.0, 0.0, 0.0]}));
    let c = step(&session, "brace/on", &state(1), Format::Json).unwrap();
    assert!(c.outputs.tau_external.iter().all(|t| t.abs() < 1e-12), "{:?}", c.outputs.tau_external);
    // A wrench in the state is the same input: 30 N is half the scenario's 60 N.
    let mut st = state(2);
    st.wrench = Some(vec![0.0, 0.0, 30.0, 0.0, 0.0, 0.0]);
    let half = step(&session, "brace/on", &st, Format::ZenohExt).unwrap();
    for (h, f) in half.outputs.tau_external.iter().zip(&full.outputs.tau_external) {
        assert!((h - 0.5 * f).abs() < 1e-9, "tau_R is linear in the wrench: {h} vs {f} / 2");
    }
    let status = declare_and_sync(&session, "brace/on/status");
    // Refused: a non-unit quaternion, an old stamp.
    put("brace/on/reference", serde_json::json!({"stamp_ns": 2, "position": [0.0, 0.0, 0.0], "quaternion": [1.0, 1.0, 0.0, 0.0]}));
    wait_status(&status, Duration::from_secs(3), |v| v["last_error"]["source"] == "reference" && v["last_error"]["field"] == "quaternion");
    put("brace/on/wrench", serde_json::json!({"stamp_ns": 1, "force": [0.0, 0.0, 1.0]}));
    wait_status(&status, Duration::from_secs(3), |v| v["last_error"]["source"] == "wrench" && v["last_error"]["field"] == "stamp_ns");
    let same = step(&session, "brace/on", &state(3), Format::Json).unwrap();
    assert!((same.outputs.position_error - half.outputs.position_error).abs() < 0.01, "the refused reference changed nothing");
    assert_eq!(same.outputs.tau_external, half.outputs.tau_external, "the refused wrench changed nothing (still the state's 30 N)");

    // The same two inputs in zenoh-ext (chosen by the sample's encoding): a target 0.05 m beside
    // the start, a measured 15 N (a quarter of the scenario's 60 N) with an explicit zero moment.
    let put_zext = |key: &str, bytes: Vec<u8>| session.put(key, bytes).encoding(Encoding::ZENOH_SERIALIZED).wait().unwrap();
    let r = ReferenceMsg {
        stamp_ns: 3,
        position: vec![start.position.x, start.position.y + 0.05, start.position.z],
        quaternion: quaternion.to_vec(),
        twist: Some(vec![0.0; 6]),
        acceleration: None,
    };
    put_zext("brace/on/reference", r.encode(Format::ZenohExt));
    let w = WrenchMsg { stamp_ns: 2, force: vec![0.0, 0.0, 15.0], moment: Some(vec![0.0; 3]) };
    put_zext("brace/on/wrench", w.encode(Format::ZenohExt));
    let c = step(&session, "brace/on", &state(4), Format::ZenohExt).unwrap();
    assert!((c.outputs.position_error - 0.05).abs() < 1e-9, "zenoh-ext reference: position error {}", c.outputs.position_error);
    for (q, f) in c.outputs.tau_external.iter().zip(&full.outputs.tau_external) {
        assert!((q - 0.25 * f).abs() < 1e-9, "zenoh-ext wrench: tau_R {q} vs {f} / 4");
    }
    // Refused in zenoh-ext, naming the field: a force of 2 values, a cut-short reference.
    put_zext("brace/on/wrench", WrenchMsg { stamp_ns: 3, force: vec![1.0, 2.0], moment: None }.encode(Format::ZenohExt));
    wait_status(&status, Duration::from_secs(3), |v| v["last_error"]["source"] == "wrench" && v["last_error"]["field"] == "force");
    let cut = ReferenceMsg { stamp_ns: 4, ..r.clone() }.encode(Format::ZenohExt);
    put_zext("brace/on/reference", cut[..cut.len() - 1].to_vec());
    wait_status(&status, Duration::from_secs(3), |v| {
        v["last_error"]["source"] == "reference" && v["last_error"]["field"] == "acceleration"
    });
    let after = step(&session, "brace/on", &state(5), Format::ZenohExt).unwrap();
    assert!(
        (after.outputs.position_error - 0.05).abs() < 1e-9 && after.outputs.tau_external == c.outputs.tau_external,
        "the refused zenoh-ext inputs changed nothing"
    );

    // Switched off: refused, naming the input.
    let off = declare_and_sync(&session, "brace/off/status");
    put("brace/off/reference", serde_json::json!({"stamp_ns": 1, "position": [0.0, 0.0, 0.0], "quaternion": [1.0, 0.0, 0.0, 0.0]}));
    wait_status(&off, Duration::from_secs(3), |v| v["last_error"]["field"] == "reference");
    put("brace/off/wrench", serde_json::json!({"stamp_ns": 1, "force": [0.0, 0.0, 0.0]}));
    wait_status(&off, Duration::from_secs(3), |v| v["last_error"]["field"] == "wrench");
    let c = step(&session, "brace/off", &state(0), Format::Json).unwrap();
    assert!(
        c.outputs.position_error < 1e-6 && c.outputs.tau_external.iter().any(|t| t.abs() > 1.0),
        "the off controller follows the scenario"
    );
}

#[test]
fn a_browse_of_the_key_space_resets_nothing_and_steps_nothing() {
    // get("**") and get("brace/*/reset") reach the reset and step queryables (their keys
    // intersect): those answer with an error naming key_expr and change nothing, so an older
    // stamp is still refused afterwards; a get on exactly the reset key still resets.
    let service = heavy_lift(&[]);
    let session = client(service.port, None);
    wait_ready(&session, PREFIX);
    step(&session, PREFIX, &start_state("heavy-lift", 5_000_000_000, 1), Format::ZenohExt).unwrap();
    for browse in ["**", "brace/*/reset", "brace/**", &format!("{PREFIX}/*")] {
        let replies = session.get(browse).timeout(std::time::Duration::from_secs(2)).wait().unwrap();
        let mut refused = 0;
        while let Ok(reply) = replies.recv() {
            if let Err(e) = reply.result() {
                let body: serde_json::Value = serde_json::from_slice(&e.payload().to_bytes()).unwrap();
                assert_eq!(body["field"], "key_expr", "{browse}: {body}");
                assert!(body["message"].as_str().unwrap().contains("nothing was changed"), "{body}");
                refused += 1;
            }
        }
        assert!(refused >= 1, "{browse}: the reset queryable saw the query and refused it");
        let older = step(&session, PREFIX, &start_state("heavy-lift", 1_000, 2), Format::ZenohExt);
        assert!(older.is_err(), "{browse} reset the controller: an older stamp was accepted");
    }
    // A change of tunables through a wildcard is refused too; through the config key it applies.
    let refused = get_json(&session, "brace/*/config", Some(r#"{"set": {"kd.z": 35.0}}"#)).unwrap().unwrap_err();
    assert_eq!(refused["field"], "key_expr", "{refused}");
    let config = get_json(&session, &format!("{PREFIX}/config"), None).unwrap().unwrap();
    assert_ne!(config["tunables"]["kd.z"], 35.0, "a wildcard changed a tunable");
    get_json(&session, &format!("{PREFIX}/reset"), None).unwrap().unwrap();
    step(&session, PREFIX, &start_state("heavy-lift", 1_000, 3), Format::ZenohExt).expect("after a real reset an older stamp is accepted");
}

#[test]
fn json_with_a_utf8_charset_parameter_is_json_and_other_charsets_are_refused() {
    use brace_service::codec::Format;
    for text in
        ["application/json;charset=utf-8", "application/json; charset=UTF-8", "text/json;charset=\"utf-8\"", "text/plain;charset=utf-8"]
    {
        assert_eq!(Format::of(Some(&Encoding::from(text))).unwrap(), Format::Json, "{text}");
    }
    assert_eq!(Format::of(Some(&Encoding::APPLICATION_JSON)).unwrap(), Format::Json);
    for text in ["application/json;charset=latin-1", "image/png", "application/cbor"] {
        let e = Format::of(Some(&Encoding::from(text))).unwrap_err();
        assert_eq!(e.field, "encoding", "{text}");
        assert!(e.message.contains(text.split(';').next().unwrap()), "{text}: {}", e.message);
    }
}

/// The service's peak resident memory (kB), from /proc.
fn peak_rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).expect("VmHWM");
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn an_oversized_message_is_dropped_before_it_is_reassembled() {
    // 32 MB on the state key and as a step query: Zenoh's default would reassemble each whole
    // (its limit is 1 GiB) before our 64 KiB check; the service's config stops it at 256 KiB, so
    // its peak memory does not grow by the message, and it keeps answering an honest client.
    let service = heavy_lift(&[]);
    let honest = client(service.port, None);
    wait_ready(&honest, PREFIX);
    step(&honest, PREFIX, &start_state("heavy-lift", 1_000_000, 1), Format::Json).unwrap();
    let before = peak_rss_kb(service.pid());
    {
        let hostile = client(service.port, None);
        let big = vec![b' '; 32 << 20];
        hostile.put(format!("{PREFIX}/state"), big.clone()).encoding(Encoding::APPLICATION_JSON).wait().unwrap();
        let replies = hostile.get(format!("{PREFIX}/step")).payload(big).timeout(Duration::from_secs(3)).wait().unwrap();
        while replies.recv().is_ok() {}
        std::thread::sleep(Duration::from_millis(500));
        let _ = hostile.close().wait();
    }
    let after = peak_rss_kb(service.pid());
    assert!(after < before + 16 * 1024, "peak memory grew from {before} kB to {after} kB");
    step(&honest, PREFIX, &start_state("heavy-lift", 2_000_000, 2), Format::Json).expect("the service keeps serving");
}

#[test]
fn idle_connections_do_not_lock_a_new_session_out() {
    // 150 TCP connections to the service's port that never send a byte; a new client session is
    // still answered within 5 s (with Zenoh's accept defaults it waited 11 s).
    let service = heavy_lift(&[]);
    let idle: Vec<std::net::TcpStream> =
        (0..150).map(|_| std::net::TcpStream::connect(("127.0.0.1", service.port)).expect("connect")).collect();
    std::thread::sleep(Duration::from_millis(200));
    let started = Instant::now();
    let session = client(service.port, None);
    let config = get_json(&session, &format!("{PREFIX}/config"), None).unwrap().unwrap();
    assert_eq!(config["robot_id"], "sawyer");
    assert!(started.elapsed() < Duration::from_secs(5), "a new session took {:?} behind 150 idle connections", started.elapsed());
    drop(idle);
}

#[test]
fn implausible_states_and_answers_get_error_replies_and_the_service_serves_on() {
    // Through Zenoh, both encodings: a velocity of 3.16e154 rad/s (it used to be answered `ok`,
    // `null_space_velocity: null`, 1e306 N m) is refused naming its entry; 1000 rad/s on every
    // joint, a state within the bounds, has an answer of millions of N m: refused naming the
    // output. The next plausible state is answered as if they never came.
    let service = heavy_lift(&[]);
    let session = client(service.port, None);
    wait_ready(&session, PREFIX);
    let first = start_state("heavy-lift", 1_000_000, 1);
    let expected = step(&session, PREFIX, &first, Format::Json).unwrap();
    for format in [Format::Json, Format::ZenohExt] {
        let mut fast = start_state("heavy-lift", 2_000_000, 2);
        fast.velocity[6] = 3.16e154;
        let e = step(&session, PREFIX, &fast, format).unwrap_err();
        assert_eq!(e["field"], "velocity[6]", "{e}");
        assert!(e["message"].as_str().unwrap().contains("qd.right_j6 is 3.16e154, outside its plausible range [-1000, 1000]"), "{e}");
        assert_eq!(e["seq"], 2);
        let mut spin = start_state("heavy-lift", 2_000_000, 3);
        spin.velocity.iter_mut().for_each(|v| *v = 1e3);
        let e = step(&session, PREFIX, &spin, format).unwrap_err();
        assert_eq!(e["field"], "controller", "{e}");
        let message = e["message"].as_str().unwrap();
        assert!(message.contains("output tau.") && message.contains("outside its plausible range [-1000000, 1000000]"), "{e}");
    }
    // Served on: a fresh service given the same two plausible states answers the same.
    let next = start_state("heavy-lift", 2_000_000, 4);
    let answer = step(&session, PREFIX, &next, Format::Json).unwrap();
    let other = heavy_lift(&[]);
    let witness = client(other.port, None);
    wait_ready(&witness, PREFIX);
    assert_eq!(step(&witness, PREFIX, &first, Format::Json).unwrap().outputs.tau, expected.outputs.tau);
    assert_eq!(step(&witness, PREFIX, &next, Format::Json).unwrap().outputs.tau, answer.outputs.tau);
}
