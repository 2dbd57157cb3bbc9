//! The ROS 2 mode through a Zenoh router, as rmw_zenoh deploys it: a router (the zenoh library's
//! router mode, in this process), `brace-service --protocol ros2` connecting to it, and a ROS-side
//! client session that publishes `sensor_msgs/msg/JointState` and reads
//! `std_msgs/msg/Float64MultiArray`. Checked: the keys, the graph tokens, every torque against
//! the engine run here on the same states, bad ROS messages refused by name while the service
//! keeps serving, the watchdog, the native keys beside it.

mod common;

use brace_control::controllers::Method;
use brace_control::runtime::RuntimeOptions;
use brace_control::scenario::Scenario;
use brace_service::codec::JointState;
use brace_service::engine::Engine;
use brace_service::ros2::cdr::{Float64MultiArray, RosJointState};
use brace_service::ros2::graph::{self, NodeTokens};
use brace_service::ros2::names::{FLOAT64_MULTI_ARRAY, JOINT_STATE};
use common::{free_port, scenario, wait_ready, Service};
use serde_json::Value;
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

const PREFIX: &str = "brace/sawyer";

/// A Zenoh router on 127.0.0.1:`port` in this process (scouting and gossip off).
fn router(port: u16) -> Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"router\"").unwrap();
    c.insert_json5("listen/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]")).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("scouting/gossip/enabled", "false").unwrap();
    zenoh::open(c).wait().unwrap()
}

/// A client of the router (what a ROS 2 node behind the router looks like to the service).
fn ros_client(port: u16) -> Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]")).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    zenoh::open(c).wait().unwrap()
}

/// `brace-service --protocol ros2` on heavy-lift, connecting to the router at `router_port`
/// (`--zenoh-config`) and listening on its own port too (`--listen`).
fn ros_service(router_port: u16, extra: &[&str]) -> Service {
    let dir = std::env::temp_dir().join(format!("brace-ros2-{}-{router_port}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let conf = dir.join("zenoh.json5");
    std::fs::write(&conf, format!("{{ connect: {{ endpoints: [\"tcp/127.0.0.1:{router_port}\"] }} }}")).unwrap();
    let path = scenario("heavy-lift");
    let mut args = vec![
        "--scenario",
        path.to_str().unwrap(),
        "--method",
        "proposed-descent",
        "--robot-id",
        "sawyer",
        "--protocol",
        "ros2",
        "--zenoh-config",
        conf.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let args: Vec<String> = args.into_iter().map(String::from).collect();
    Service::start(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

struct Arm {
    joints: Vec<String>,
    q0: Vec<f64>,
}

fn arm() -> Arm {
    let s = Scenario::load(scenario("heavy-lift")).unwrap();
    let m = &s.model;
    let physical: Vec<usize> = (0..m.nv()).filter(|&i| !m.joints[i].is_virtual).collect();
    Arm { joints: physical.iter().map(|&i| m.joints[i].name.clone()).collect(), q0: physical.iter().map(|&i| s.q0[i]).collect() }
}

/// A broadcaster's message: our joints reversed, with two joints that are not ours in between.
fn broadcast(arm: &Arm, k: i64, q: &[f64], qd: &[f64]) -> RosJointState {
    let stamp = 1_000_000_000 + k * 1_000_000;
    let mut name = vec!["head_pan".to_string()];
    let (mut position, mut velocity) = (vec![0.3], vec![0.0]);
    for i in (0..arm.joints.len()).rev() {
        name.push(arm.joints[i].clone());
        position.push(q[i]);
        velocity.push(qd[i]);
        if i == 3 {
            name.push("gripper_l".into());
            position.push(f64::NAN); // not ours: not read
            velocity.push(0.0);
        }
    }
    RosJointState {
        stamp: ((stamp / 1_000_000_000) as i32, (stamp % 1_000_000_000) as u32),
        frame_id: "".into(),
        name,
        position,
        velocity,
        effort: vec![],
    }
}

fn put_state(publisher: &zenoh::pubsub::Publisher<'_>, payload: Vec<u8>, seq: i64, encoding: Option<Encoding>) {
    let att = graph::attachment(seq, 0, &[7; 16]);
    let mut put = publisher.put(payload).attachment(&att[..]);
    if let Some(e) = encoding {
        put = put.encoding(e);
    }
    put.wait().unwrap();
}

fn next(sub: &Subscriber<FifoChannelHandler<Sample>>, within: Duration) -> Option<Sample> {
    sub.recv_timeout(within).ok().flatten()
}

fn wait_status(sub: &Subscriber<FifoChannelHandler<Sample>>, within: Duration, until: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + within;
    while let Some(left) = deadline.checked_duration_since(Instant::now()) {
        if let Some(sample) = next(sub, left) {
            let v: Value = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
            if until(&v) {
                return v;
            }
        }
    }
    panic!("no matching status within {within:?}");
}

#[test]
fn ros2_mode_through_a_router_equals_the_engine_and_refuses_bad_messages_by_name() {
    let router_port = free_port();
    let _router = router(router_port);
    let service = ros_service(router_port, &["--watchdog-ms", "60000"]);
    assert!(service.serving.contains("protocols=ros2"), "{}", service.serving);
    assert!(service.serving.contains(&format!("connect=tcp/127.0.0.1:{router_port}")), "{}", service.serving);
    let ros = ros_client(router_port);
    // The native keys answer through the router too.
    let config = wait_ready(&ros, PREFIX);
    let arm = arm();
    assert_eq!(config["protocol"], "ros2");
    assert_eq!(config["joints"], serde_json::json!(arm.joints));
    let r = &config["ros2"];
    assert_eq!(r["commands"]["joints"], serde_json::json!(arm.joints), "the command's data order");
    let states_key = format!("0/joint_states/{}/{}", JOINT_STATE.dds_name, JOINT_STATE.hash);
    let commands_key = format!("0/effort_controller/commands/{}/{}", FLOAT64_MULTI_ARRAY.dds_name, FLOAT64_MULTI_ARRAY.hash);
    assert_eq!(r["joint_states"]["key_expr"], states_key.as_str());
    assert_eq!(r["commands"]["key_expr"], commands_key.as_str());

    // The graph: node, subscription and publisher tokens, as a ROS 2 graph cache reads them.
    let zid = config["session_id"].as_str().unwrap();
    let node = want_tokens(zid);
    let tokens: Vec<String> = ros
        .liveliness()
        .get("@ros2_lv/**")
        .timeout(Duration::from_secs(5))
        .wait()
        .unwrap()
        .iter()
        .filter_map(|r| r.result().ok().map(|s| s.key_expr().to_string()))
        .collect();
    for t in [&node.node, &node.subscription, &node.publisher] {
        assert!(tokens.contains(t), "token {t} not among {tokens:?}");
    }
    let gid: String = node.publisher_gid.iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(r["commands"]["publisher_gid"], gid.as_str());
    assert!(node.node.starts_with(&format!("@ros2_lv/0/{zid}/0/0/NN/%/%/brace_controller")));

    let commands = ros.declare_subscriber(commands_key.clone()).wait().unwrap();
    let status = ros.declare_subscriber(format!("{PREFIX}/status")).wait().unwrap();
    let publisher = ros.declare_publisher(states_key.clone()).wait().unwrap();
    wait_ready(&ros, PREFIX); // the declarations have reached the service

    // The same states through an engine in this process: every torque equal to the bit.
    let s = Scenario::load(scenario("heavy-lift")).unwrap();
    let mut engine = Engine::new(&s.controller_setup(), RuntimeOptions::new(Method::ProposedDescent)).unwrap();
    let n = arm.joints.len();
    let encodings = [None, Some(Encoding::APPLICATION_CDR), Some(Encoding::ZENOH_BYTES), Some(Encoding::APPLICATION_JSON)];
    let mut last_seq = 0;
    for k in 0..40i64 {
        let q: Vec<f64> = arm.q0.iter().enumerate().map(|(i, q)| q + 1e-3 * (k as f64) * (i as f64 + 1.0)).collect();
        let qd: Vec<f64> = (0..n).map(|i| 0.01 * (i as f64 - 3.0)).collect();
        let msg = broadcast(&arm, k, &q, &qd);
        let mut payload = msg.encode();
        if k % 3 == 1 {
            payload.extend([0; 4]); // a writer's trailing alignment
        }
        put_state(&publisher, payload, k + 1, encodings[k as usize % 4].clone());
        let sample = next(&commands, Duration::from_secs(10)).unwrap_or_else(|| panic!("no command for state {k}"));
        let got = Float64MultiArray::decode(&sample.payload().to_bytes()).unwrap();
        assert_eq!(got.dim, vec![("joints".to_string(), n as u32, n as u32)]);
        assert_eq!(got.data_offset, 0);
        let state = JointState {
            stamp_ns: 1_000_000_000 + k * 1_000_000,
            seq: (k + 1) as u64,
            name: arm.joints.clone(),
            position: q,
            velocity: qd,
            wrench: None,
        };
        let want = engine.accept(&state, false).unwrap().outputs.tau.clone();
        assert_eq!(got.data, want, "state {k}: the ROS command's torques are the engine's, chain order");
        let att = graph::read_attachment(sample.attachment().map(|a| a.to_bytes()).as_deref()).unwrap();
        assert_eq!(att.seq, last_seq + 1, "rmw_zenoh sequence numbers count from 1");
        last_seq = att.seq;
        assert_eq!(att.gid, node.publisher_gid, "the GID is the publisher token's");
        assert!(att.source_timestamp_ns > 1_600_000_000_000_000_000, "wall-clock ns");
    }

    // Bad ROS messages: no command, an error in status naming the field, the service keeps serving.
    let good = |k: i64| broadcast(&arm, k, &arm.q0, &vec![0.0; n]);
    let truncated = good(100).encode()[..60].to_vec();
    let mut missing = good(101);
    let at = missing.name.iter().position(|j| j == &arm.joints[2]).unwrap();
    missing.name.remove(at);
    missing.position.remove(at);
    missing.velocity.remove(at);
    let mut nan = good(102);
    let at = nan.name.iter().position(|j| j == &arm.joints[4]).unwrap();
    nan.position[at] = f64::NAN;
    let nan_field = format!("position[{at}]"); // the message's entry, not the chain index 4
                                               // A ROS 2 publisher of another version of JointState: its own key (never read) and its
                                               // graph token, which is how the service finds it.
    let wrong_key = states_key.replace("RIHS01_a1", "RIHS01_ff");
    let wrong_hash = ros.declare_publisher(wrong_key.clone()).wait().unwrap();
    let talker_token = format!(
        "@ros2_lv/0/{}/0/1/MP/%/%/talker/%joint_states/{}/{}/::,10:,:,:,,",
        ros.zid(),
        JOINT_STATE.dds_name,
        wrong_key.rsplit('/').next().unwrap()
    );
    wait_ready(&ros, PREFIX);
    type Send<'a> = Box<dyn Fn() + 'a>;
    // A value outside its plausible range (the runtime's check): named at its entry in the
    // message (chain joint 4 is entry 3 of the broadcaster's order), not in chain order.
    let mut huge = good(105);
    let at = huge.name.iter().position(|j| j == &arm.joints[4]).unwrap();
    assert_ne!(at, 4);
    huge.position[at] = 1e300;
    let huge_field = format!("position[{at}]");
    let cases: Vec<(&str, Send)> = vec![
        ("header.stamp", Box::new(|| put_state(&publisher, good(0).encode(), 205, None))),
        (huge_field.as_str(), Box::new(|| put_state(&publisher, huge.encode(), 206, None))),
        ("payload", Box::new(|| put_state(&publisher, vec![0, 1, 0], 200, None))),
        ("name[", Box::new(|| put_state(&publisher, truncated.clone(), 201, None))),
        ("attachment", Box::new(|| publisher.put(good(103).encode()).wait().unwrap())),
        ("name", Box::new(|| put_state(&publisher, missing.encode(), 202, None))),
        (nan_field.as_str(), Box::new(|| put_state(&publisher, nan.encode(), 203, None))),
    ];
    for (field, send) in &cases {
        send();
        let st = wait_status(&status, Duration::from_secs(5), |v| {
            v["state"] == "error"
                && v["last_error"]["field"].as_str().is_some_and(|f| f == *field || (field.ends_with('[') && f.starts_with(field)))
        });
        assert_eq!(st["last_error"]["source"], "state");
        assert!(next(&commands, Duration::from_millis(50)).is_none(), "{field}: no command for a refused message");
    }
    put_state(&wrong_hash, good(104).encode(), 204, None);
    let talker = ros.liveliness().declare_token(talker_token).wait().unwrap();
    let st = wait_status(&status, Duration::from_secs(5), |v| v["last_error"]["field"] == "key_expr");
    let message = st["last_error"]["message"].as_str().unwrap();
    assert!(message.contains("publisher /talker") && message.contains("another version"), "{st}");
    assert!(next(&commands, Duration::from_millis(50)).is_none(), "its samples are not read");
    drop(talker);
    // The next good state is answered.
    put_state(&publisher, good(110).encode(), 300, None);
    assert!(next(&commands, Duration::from_secs(10)).is_some(), "the service keeps serving");
    wait_status(&status, Duration::from_secs(5), |v| v["state"] == "running");
    // The native lock-step key answers beside the ROS topics, with its checks.
    let native = JointState {
        stamp_ns: 1_200_000_000,
        seq: 9,
        name: arm.joints.clone(),
        position: arm.q0.clone(),
        velocity: vec![0.0; n],
        wrench: None,
    };
    let command = common::step(&ros, PREFIX, &native, brace_service::codec::Format::ZenohExt).expect("a native step answered");
    assert_eq!(command.seq, 9);
    let mut bad = native.clone();
    bad.stamp_ns = 1_300_000_000;
    bad.position[0] = f64::NAN;
    let refused = common::step(&ros, PREFIX, &bad, brace_service::codec::Format::ZenohExt).unwrap_err();
    assert_eq!(refused["field"], "position[0]", "{refused}");
    drop(service);
}

/// The tokens of the default node, id 0 (the service's first), on session `zid`.
fn want_tokens(zid: &str) -> NodeTokens {
    NodeTokens::new(
        0,
        zid,
        0,
        "",
        "brace_controller",
        graph::Entity { topic: "/joint_states", ty: &JOINT_STATE },
        graph::Entity { topic: "/effort_controller/commands", ty: &FLOAT64_MULTI_ARRAY },
    )
}

#[test]
fn ros2_watchdog_goes_stale_and_resumes_and_options_name_what_is_wrong() {
    let router_port = free_port();
    let _router = router(router_port);
    let service = ros_service(
        router_port,
        &["--watchdog-ms", "100", "--ros-domain-id", "5", "--ros-namespace", "/lab", "--joint-states-topic", "joint_states"],
    );
    let ros = ros_client(router_port);
    let config = wait_ready(&ros, PREFIX);
    let states_key = config["ros2"]["joint_states"]["key_expr"].as_str().unwrap().to_string();
    assert!(states_key.starts_with("5/lab/joint_states/"), "{states_key}");
    let commands_key = config["ros2"]["commands"]["key_expr"].as_str().unwrap().to_string();
    assert!(commands_key.starts_with("5/effort_controller/commands/"), "{commands_key}");
    let commands = ros.declare_subscriber(commands_key).wait().unwrap();
    let status = ros.declare_subscriber(format!("{PREFIX}/status")).wait().unwrap();
    let publisher = ros.declare_publisher(states_key).wait().unwrap();
    wait_ready(&ros, PREFIX);
    let arm = arm();
    let n = arm.joints.len();
    let sent = Instant::now();
    put_state(&publisher, broadcast(&arm, 0, &arm.q0, &vec![0.0; n]).encode(), 1, None);
    assert!(next(&commands, Duration::from_secs(10)).is_some());
    let st = wait_status(&status, Duration::from_secs(5), |v| v["state"] == "stale");
    assert!(sent.elapsed() >= Duration::from_millis(100), "stale only after the watchdog period");
    assert_eq!(st["counters"]["commands_sent"], 1, "nothing published while stale");
    assert!(next(&commands, Duration::from_millis(100)).is_none());
    put_state(&publisher, broadcast(&arm, 1000, &arm.q0, &vec![0.0; n]).encode(), 2, None);
    assert!(next(&commands, Duration::from_secs(10)).is_some(), "resumes on the next state");
    wait_status(&status, Duration::from_secs(5), |v| v["state"] == "running");
    drop(service);

    // Usage errors name the option.
    let exe = env!("CARGO_BIN_EXE_brace-service");
    let path = scenario("heavy-lift");
    let run = |args: &[&str]| {
        let base = ["--scenario", path.to_str().unwrap(), "--method", "mke", "--robot-id", "a"];
        let out = std::process::Command::new(exe).args(base).args(args).output().unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (code, err) = run(&["--node-name", "x"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--node-name needs --protocol ros2"), "{err}");
    let (code, err) = run(&["--protocol", "ros2", "--ros-namespace", "lab"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("ros2.namespace"), "{err}");
    let (code, err) = run(&["--protocol", "ros2", "--ros-domain-id", "300"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--ros-domain-id"), "{err}");
    let out = std::process::Command::new(exe)
        .args(["--scenario", path.to_str().unwrap(), "--method", "mke", "--robot-id", "a", "--protocol", "ros2"])
        .env("ROS_DOMAIN_ID", "seven")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("ROS_DOMAIN_ID=\"seven\": expected an integer from 0 to 232"), "{err}");
}

#[test]
fn ros2_domain_defaults_to_ros_domain_id_and_the_option_wins() {
    let path = scenario("heavy-lift");
    let base = ["--scenario", path.to_str().unwrap(), "--method", "mke", "--robot-id", "sawyer", "--protocol", "ros2"];
    let service = Service::start_with_env(&base, &[("ROS_DOMAIN_ID", "7")]);
    let session = common::client(service.port, None);
    let config = wait_ready(&session, PREFIX);
    assert_eq!(config["ros2"]["domain_id"], 7);
    assert!(config["ros2"]["joint_states"]["key_expr"].as_str().unwrap().starts_with("7/joint_states/"));
    drop(service);
    let mut args = base.to_vec();
    args.extend(["--ros-domain-id", "9"]);
    let service = Service::start_with_env(&args, &[("ROS_DOMAIN_ID", "7")]);
    let session = common::client(service.port, None);
    assert_eq!(wait_ready(&session, PREFIX)["ros2"]["domain_id"], 9);
}
