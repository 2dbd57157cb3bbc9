//! The hardened config (controller-service/config/hardened.json5): user/password authentication
//! and access control. A session without credentials cannot get a state accepted or a tunable
//! changed; the plant may step but not change the config; the operator may change the config.

mod common;

use brace_service::codec::Format;
use common::{client, get_json, repo, scenario, step, Service};
use serde_json::Value;
use std::time::{Duration, Instant};
use zenoh::Wait;

fn credentials(user: &str, password: &str) -> String {
    format!("{{ transport: {{ auth: {{ usrpwd: {{ user: \"{user}\", password: \"{password}\" }} }} }} }}")
}

/// The shipped hardened config in `dir`, its user dictionary (plant, operator) written beside it.
fn hardened_config(dir: &std::path::Path) -> std::path::PathBuf {
    let users = dir.join("users.txt");
    std::fs::write(&users, "plant:plant-secret\noperator:operator-secret\n").unwrap();
    let shipped = std::fs::read_to_string(repo().join("controller-service/config/hardened.json5")).unwrap();
    assert!(shipped.contains("/etc/brace/zenoh-users.txt"));
    let config = dir.join("hardened.json5");
    std::fs::write(&config, shipped.replace("/etc/brace/zenoh-users.txt", users.to_str().unwrap())).unwrap();
    config
}

/// The service on heavy-lift (`proposed-descent`, robot `sawyer`) under the Zenoh config `config`,
/// with `extra` arguments.
fn heavy_lift(config: &std::path::Path, extra: &[&str]) -> Service {
    let path = scenario("heavy-lift");
    let mut args = vec![
        "--scenario",
        path.to_str().unwrap(),
        "--method",
        "proposed-descent",
        "--robot-id",
        "sawyer",
        "--zenoh-config",
        config.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    Service::start(&args)
}

fn wait_config(session: &zenoh::Session) -> Value {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        if let Ok(Ok(v)) = get_json(session, "brace/sawyer/config", None) {
            return v;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("the operator cannot read the config");
}

#[test]
fn without_credentials_nothing_is_accepted_and_acl_separates_plant_and_operator() {
    let dir = brace_testkit::TempDir::new("auth");
    let config = hardened_config(dir.path());
    let service = heavy_lift(&config, &[]);
    let operator = client(service.port, Some(&credentials("operator", "operator-secret")));
    let before = wait_config(&operator);
    let plant = client(service.port, Some(&credentials("plant", "plant-secret")));
    let state = |stamp: i64, seq: u64| {
        let mut s = brace_service::codec::JointState {
            stamp_ns: stamp,
            seq,
            name: before["joints"].as_array().unwrap().iter().map(|j| j.as_str().unwrap().to_string()).collect(),
            ..Default::default()
        };
        s.position = vec![0.1; s.name.len()];
        s.velocity = vec![0.0; s.name.len()];
        s
    };
    // The plant can step (after its declarations have propagated).
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut stepped = None;
    let mut seq = 0;
    while Instant::now() < deadline && stepped.is_none() {
        seq += 1;
        let replies = plant
            .get("brace/sawyer/step")
            .payload(state(seq as i64 * 1_000_000, seq).encode(Format::Json))
            .encoding(Format::Json.encoding())
            .timeout(Duration::from_secs(2))
            .wait()
            .unwrap();
        if let Ok(r) = replies.recv() {
            stepped = Some(r.result().is_ok());
        }
    }
    assert_eq!(stepped, Some(true), "the authenticated plant gets a command");
    assert!(step(&plant, "brace/sawyer", &state(1_000_000_000, 999), Format::ZenohExt).is_ok());

    // A session without credentials: no state accepted, no tunable changed, no reply at all.
    let intruder = client(service.port, None);
    std::thread::sleep(Duration::from_millis(500));
    let publisher = intruder.declare_publisher("brace/sawyer/state").wait().unwrap();
    for k in 0..20u64 {
        publisher
            .put(state(2_000_000_000 + k as i64 * 1_000_000, 5000 + k).encode(Format::Json))
            .encoding(Format::Json.encoding())
            .wait()
            .unwrap();
    }
    let replies = intruder
        .get("brace/sawyer/config")
        .payload(r#"{"set": {"kp.x": 1.0}}"#)
        .encoding(Format::Json.encoding())
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    assert!(replies.recv().is_err(), "no reply reaches a session without credentials");
    let replies = intruder
        .get("brace/sawyer/step")
        .payload(state(3_000_000_000, 6000).encode(Format::Json))
        .timeout(Duration::from_secs(2))
        .wait()
        .unwrap();
    assert!(replies.recv().is_err());
    // Wrong password: the same.
    let liar = client(service.port, Some(&credentials("operator", "guess")));
    let replies = liar.get("brace/sawyer/config").payload(r#"{"set": {"kp.x": 2.0}}"#).timeout(Duration::from_secs(2)).wait().unwrap();
    assert!(replies.recv().is_err(), "a wrong password gets nothing");

    // The plant may not change the config (access control).
    let replies = plant.get("brace/sawyer/config").payload(r#"{"set": {"kp.x": 3.0}}"#).timeout(Duration::from_secs(2)).wait().unwrap();
    assert!(replies.recv().is_err(), "the plant cannot query config");

    // The operator sees nothing changed, and may change a tunable.
    let after = wait_config(&operator);
    assert_eq!(after["tunables"]["kp.x"], before["tunables"]["kp.x"]);
    let changed = get_json(&operator, "brace/sawyer/config", Some(r#"{"set": {"kp.x": 350.0}}"#)).unwrap().unwrap();
    assert_eq!(changed["tunables"]["kp.x"], 350.0);
    // And the intruder's states never reached the controller: the next plant state with a stamp
    // before the intruder's is still accepted (the last accepted stamp is the plant's).
    assert!(step(&plant, "brace/sawyer", &state(1_500_000_000, 1000), Format::Json).is_ok(), "no intruder state was accepted");
}

#[test]
fn a_refused_authentication_is_logged_at_the_default_level() {
    // RUST_LOG unset: the service's own default filter. A wrong password leaves a line naming it;
    // an accepted session leaves one too; the log (a file, not a terminal) has no colour codes.
    let dir = brace_testkit::TempDir::new("auth-log");
    let config = hardened_config(dir.path());
    let log = dir.join("service.log");
    let path = scenario("heavy-lift");
    let service = Service::start_logging_to(
        &log,
        &["--scenario", path.to_str().unwrap(), "--method", "proposed", "--robot-id", "sawyer", "--zenoh-config", config.to_str().unwrap()],
    );
    let operator = client(service.port, Some(&credentials("operator", "operator-secret")));
    wait_config(&operator);
    let _liar = client(service.port, Some(&credentials("operator", "guess")));
    let deadline = Instant::now() + Duration::from_secs(10);
    let text = loop {
        let text = std::fs::read_to_string(&log).unwrap();
        if text.contains("Invalid password") || Instant::now() > deadline {
            break text;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(text.contains("Invalid password"), "no line for the refused session in the default log:\n{text}");
    assert!(text.contains("New transport link accepted from"), "no line for the accepted session:\n{text}");
    assert!(!text.contains('\u{1b}'), "colour codes in a log file");
    drop(operator);
}

#[test]
fn hardened_ros2_controller_serves_the_plant_and_shows_its_graph() {
    use brace_service::ros2::cdr::{Float64MultiArray, RosJointState};
    use brace_service::ros2::graph;
    let dir = brace_testkit::TempDir::new("auth-ros2");
    let config = hardened_config(dir.path());
    // --listen (the test's port) with the ROS 2 default of connecting to a router (none here).
    let service = heavy_lift(&config, &["--protocol", "ros2"]);
    let operator = client(service.port, Some(&credentials("operator", "operator-secret")));
    let cfg = wait_config(&operator); // the config is the operator's to read
    let plant = client(service.port, Some(&credentials("plant", "plant-secret")));
    let ros = &cfg["ros2"];
    let joints: Vec<String> = cfg["joints"].as_array().unwrap().iter().map(|j| j.as_str().unwrap().to_string()).collect();
    let commands = plant.declare_subscriber(ros["commands"]["key_expr"].as_str().unwrap()).wait().unwrap();
    let publisher = plant.declare_publisher(ros["joint_states"]["key_expr"].as_str().unwrap().to_string()).wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut got = None;
    let mut k = 0;
    while got.is_none() && Instant::now() < deadline {
        k += 1;
        let msg = RosJointState {
            stamp: (1, k * 1_000_000),
            name: joints.clone(),
            position: vec![0.1; joints.len()],
            velocity: vec![0.0; joints.len()],
            ..Default::default()
        };
        publisher.put(msg.encode()).attachment(&graph::attachment(k as i64, 0, &[1; 16])[..]).wait().unwrap();
        got = commands.recv_timeout(Duration::from_millis(500)).ok().flatten();
    }
    let got = got.expect("the authenticated plant gets a Float64MultiArray under the hardened config");
    assert_eq!(Float64MultiArray::decode(&got.payload().to_bytes()).unwrap().data.len(), joints.len());
    let tokens = |s: &zenoh::Session| -> usize {
        s.liveliness().get("@ros2_lv/**").timeout(Duration::from_secs(3)).wait().unwrap().iter().filter(|r| r.result().is_ok()).count()
    };
    assert_eq!(tokens(&plant), 3, "node, subscription and publisher tokens");
    assert_eq!(tokens(&operator), 3, "the operator sees the graph too");
}
