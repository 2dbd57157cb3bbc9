//! Hostile input to the library. Each test is one fault, fixed at its root.

mod common;

use brace_control::controllers::Method;
use brace_control::limits::{self, work};
use brace_control::plant::{Integrator, Plant};
use brace_control::scenario::{check_control_rate, Scenario, RK4_STABILITY_LIMIT, RK4_STEP_LIMIT};
use brace_control::simulation::{simulate, simulate_with};
use brace_control::weighting::joint_limit_gradient;
use brace_control::{ik, ExternalWrench, Model, WrenchAxes};
use nalgebra::{Matrix2, Vector3};
use std::path::Path;

fn scenario_path(name: &str) -> String {
    format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// blasting-b edited by `edit`, resolved (robot relative to the shipped file).
fn blasting(edit: impl Fn(String) -> String) -> Result<Scenario, String> {
    let path = scenario_path("blasting-b");
    let text = edit(std::fs::read_to_string(&path).unwrap());
    Scenario::from_str(&text, Path::new(&path)).map_err(|e| e.to_string())
}

fn short(s: String) -> String {
    s.replace("duration = 10.0", "duration = 1.5")
}

fn expect_err(result: Result<Scenario, String>, parts: &[&str]) -> String {
    let err = match result {
        Ok(_) => panic!("expected an error containing {parts:?}"),
        Err(e) => e,
    };
    for part in parts {
        assert!(err.contains(part), "error {err:?} lacks {part:?}");
    }
    err
}

// ---- 2. unbounded work and memory -------------------------------------------------------------

#[test]
fn run_length_and_density_are_bounded_with_the_field_named() {
    // 1e9 plant steps, 1e8 control steps, zero steps, a rate that does not divide.
    expect_err(
        blasting(|s| s.replace("plant_rate = 2000.0", "plant_rate = 1e8")),
        &["field `timing.plant_rate`", "plant steps", "MAX_PLANT_STEPS"],
    );
    expect_err(
        blasting(|s| s.replace("duration = 10.0", "duration = 1e5")),
        &["field `timing.duration`", "control steps", "MAX_CONTROL_STEPS"],
    );
    expect_err(
        blasting(|s| {
            s.replace("duration = 10.0", "duration = 5000.0")
                .replace("record_rate = 100.0", "record_rate = 1000.0")
                .replace("plant_rate = 2000.0", "plant_rate = 1000.0")
        }),
        &["field `timing.record_rate`", "5000000 recorded rows", "MAX_RECORDED_ROWS"],
    );
    expect_err(blasting(|s| s.replace("duration = 10.0", "duration = 0.0004")), &["field `timing.duration`", "less than one control step"]);
    expect_err(blasting(|s| s.replace("record_rate = 100.0", "record_rate = 300.0")), &["field `timing.record_rate`", "3.3333"]);
}

#[test]
fn a_device_or_huge_file_is_not_read_to_the_end() {
    // A device is refused before it is opened; a regular file over the limit (sparse: its size
    // costs no disk) is refused after the limit plus one byte.
    let e = Model::from_urdf_file("/dev/zero", "base", "tip").unwrap_err().to_string();
    assert!(e.contains("/dev/zero") && e.contains("is a device"), "{e}");
    let e =
        expect_err(blasting(|s| s.replace("robot = \"../arm6-ball.urdf\"", "robot = \"/dev/zero\"")), &["field `robot`", "is a device"]);
    assert!(e.len() < 400, "{e}");
    let e = brace_control::scenario::Scenario::load("/dev/zero").unwrap_err().to_string();
    assert!(e.contains("is a device"), "{e}");
    let dir = brace_testkit::TempDir::new("huge-files");
    let huge = dir.join("huge.urdf");
    std::fs::File::create(&huge).unwrap().set_len(brace_control::limits::MAX_URDF_BYTES + 4096).unwrap();
    let e = Model::from_urdf_file(&huge, "base", "tip").unwrap_err().to_string();
    assert!(e.contains("larger than the limit"), "{e}");
    let huge = dir.join("huge.toml");
    std::fs::File::create(&huge).unwrap().set_len(brace_control::limits::MAX_SCENARIO_BYTES + 1).unwrap();
    let e = brace_control::scenario::Scenario::load(&huge).unwrap_err().to_string();
    assert!(e.contains("larger than the limit"), "{e}");
}

/// A URDF of an arm whose tip hangs below `n` fixed links in a chain.
fn fixed_chain(n: usize) -> String {
    let mut text = String::from(concat!(
        "<robot name=\"big\">\n<link name=\"base\"/>\n",
        "<link name=\"l0\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" ixy=\"0\" ixz=\"0\" iyy=\"0.01\" iyz=\"0\" izz=\"0.01\"/></inertial></link>\n",
        "<joint name=\"j0\" type=\"revolute\"><parent link=\"base\"/><child link=\"l0\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/></joint>\n",
    ));
    for i in 1..=n {
        text.push_str(&format!(
            "<link name=\"l{i}\"/><joint name=\"f{i}\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"l{i}\"/><origin xyz=\"0 0 0.001\"/></joint>\n",
            i - 1
        ));
    }
    text + "</robot>\n"
}

#[test]
fn loading_is_linear_in_the_number_of_links() {
    // Work units (elements visited, ancestor steps, tree-walk steps) for n and 2n links: the
    // loop check used to walk from every link to the root, n^2 / 2 steps on a chain.
    let units = |n: usize| {
        let text = fixed_chain(n);
        let (model, units) = work::measure(|| Model::from_urdf_str(&text, "chain.urdf", "base", &format!("l{n}")));
        assert_eq!(model.unwrap().frames.len(), n + 2);
        units
    };
    let (a, b) = (units(1000), units(2000));
    assert!(b < 2 * a + 100, "work for 1000 links {a}, for 2000 links {b}: not linear");
    assert!(a < 10 * 1000, "{a} work units for 1000 links");
}

#[test]
fn deep_nesting_is_refused_before_the_recursive_parser() {
    let depth = 200_000;
    let text = format!("<robot name=\"x\"><link name=\"base\"/>{}{}</robot>", "<x>".repeat(depth), "</x>".repeat(depth));
    let (result, units) = work::measure(|| Model::from_urdf_str(&text, "deep.urdf", "base", "base"));
    let e = result.unwrap_err().to_string();
    assert!(e.contains("deep.urdf") && e.contains("nested") && e.contains(&format!("at most {}", limits::MAX_URDF_DEPTH)), "{e}");
    assert!(units < 100, "{units} work units before refusing");
}

#[test]
fn a_long_junk_line_is_quoted_as_a_short_excerpt() {
    let junk = format!("name = \"x\" {}", "garbage ".repeat(100_000));
    let e = Scenario::from_str(&junk, Path::new("junk.toml")).unwrap_err().to_string();
    assert!(e.len() < 600, "{} bytes of error: {}", e.len(), &e[..200.min(e.len())]);
    assert!(e.contains("junk.toml") && e.contains("line 1"), "{e}");
    let big = "x".repeat(limits::MAX_SCENARIO_BYTES as usize + 1);
    let e = Scenario::from_str(&big, Path::new("big.toml")).unwrap_err().to_string();
    assert!(e.contains("larger than the limit") && e.len() < 200, "{e}");
}

#[test]
fn names_echoed_in_messages_are_bounded() {
    let long = "n".repeat(100_000);
    let text = format!("<robot name=\"r\"><link name=\"base\"/><link name=\"{long}\"/></robot>");
    let e = Model::from_urdf_str(&text, "long.urdf", "base", "base").unwrap_err().to_string();
    assert!(e.contains("long.urdf") && e.contains("line 1") && e.contains("MAX_NAME_BYTES") && e.len() < 400, "{e}");
    let e = expect_err(
        blasting(|s| s.replace("frame = \"frame6\"", &format!("frame = \"{long}\""))),
        &["field `wrench.frame`", "no frame named"],
    );
    assert!(e.len() < 2000, "{} bytes", e.len());
    let e = expect_err(
        blasting(|s| s.replace("task_frame = \"virtual_ee\"", &format!("task_frame = \"{long}\""))),
        &["field `robot`", "no link named"],
    );
    assert!(e.len() < 2000, "{} bytes", e.len());
}

#[test]
fn simulate_streams_every_row_and_keeps_a_bounded_plot_copy() {
    // 4.5 s at a 1 kHz record rate: 4500 rows, more than the plot copy holds.
    let s = blasting(|s| s.replace("duration = 10.0", "duration = 4.5").replace("record_rate = 100.0", "record_rate = 1000.0")).unwrap();
    let mut rows = 0usize;
    let mut last_time = -1.0;
    let result = simulate_with(
        &s,
        Method::MkeDamped,
        |_| {},
        |r| {
            assert!(r.time > last_time && r.q.len() == 9);
            last_time = r.time;
            rows += 1;
            Ok::<(), String>(())
        },
    )
    .unwrap();
    assert_eq!(rows, 4500);
    assert!(
        result.records.len() <= limits::MAX_PLOT_ROWS + 1 && result.records.len() >= limits::MAX_PLOT_ROWS / 2,
        "{}",
        result.records.len()
    );
    assert_eq!(result.records.last().unwrap().time, last_time, "the plot copy ends with the last row");
    // The sink's error stops the run and is reported.
    let mut count = 0;
    let err = simulate_with(
        &s,
        Method::MkeDamped,
        |_| {},
        |_| {
            count += 1;
            if count == 10 {
                Err("disk full")
            } else {
                Ok(())
            }
        },
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("disk full") && err.contains("mke-damped"), "{err}");
    // The CSV columns: one header, one line per row, as many values as columns.
    let short = blasting(short).unwrap();
    let columns = brace_control::timeseries::Columns::new(&short, Method::Proposed).unwrap();
    let mut writer = brace_control::timeseries::CsvWriter::new(Vec::new(), columns).unwrap();
    simulate_with(&short, Method::Proposed, |_| {}, |r| writer.write(r)).unwrap();
    let text = String::from_utf8(writer.finish().unwrap()).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 152);
    let columns = lines[0].split(',').count();
    // t; q, qd, tau, tau_R, disturbance, saturated, rate_limited of the 6 physical joints; 9
    // scalars (h ... singularity_damping, the two shortfalls); q_virtual, qd_virtual,
    // virtual_limit_excursion of the 3 virtual joints; status.
    assert_eq!(columns, 1 + 7 * 6 + 9 + 3 * 3 + 1);
    assert!(lines[0].starts_with("t,q.joint1,"), "{}", lines[0]);
    assert!(lines.iter().all(|l| l.split(',').count() == columns));
}

// ---- 1. zero-range joints ----------------------------------------------------------------------

#[test]
fn zero_range_joint_is_refused_by_the_loader_naming_it() {
    let path = common::robot_path("arm6.urdf");
    let text = std::fs::read_to_string(&path).unwrap();
    let joint3 = text.find("<joint name=\"joint3\"").unwrap();
    let limit = joint3 + text[joint3..].find("<limit").unwrap();
    let end = limit + text[limit..].find("/>").unwrap() + 2;
    for (lower, upper) in [("0.5", "0.5"), ("0.5", "0.5000001")] {
        let edited =
            format!("{}<limit lower=\"{lower}\" upper=\"{upper}\" velocity=\"3.0\" effort=\"10.0\"/>{}", &text[..limit], &text[end..]);
        let e = Model::from_urdf_str(&edited, "arm6.urdf", "base_link", "frame6").unwrap_err().to_string();
        assert!(e.contains("joint 'joint3'") && e.contains("type=\"fixed\"") && e.contains("arm6.urdf:"), "{e}");
    }
}

#[test]
fn consumers_of_limits_survive_a_zero_range_joint_in_a_hand_built_model() {
    let mut model = common::arm6();
    model.joints[2].limits.lower = 0.5;
    model.joints[2].limits.upper = 0.5;
    // IK: clamps to the middle instead of panicking in f64::clamp.
    let q = vec![0.1, 0.2, 0.5, 0.1, 0.2, 0.1];
    let mut data = brace_control::Data::new(&model);
    brace_control::forward_kinematics(&model, &mut data, &q).unwrap();
    let pose = brace_control::frame_pose(&model, &data, model.tip);
    let solved = ik::inverse_kinematics(&model, model.tip, &pose.translation, &pose.rotation, &[0.0; 6]);
    if let Ok(solution) = solved {
        assert_eq!(solution[2], 0.5, "the locked joint stays at its only position");
    }
    // Eq. 32: no gradient, never NaN.
    assert_eq!(joint_limit_gradient(0.5, 0.5, 0.5, 1.0), 0.0);
    assert_eq!(joint_limit_gradient(0.7, 0.5, 0.5, 1.0), 0.0);
    // The plant reports any motion of such a joint as a violation.
    let wrench = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::zeros());
    let mut plant = Plant::new(&model, &q, &[0.0; 6], wrench, Integrator::SemiImplicitEuler, 1000.0).unwrap();
    let tau = nalgebra::DVector::zeros(6);
    plant.advance(&model, &tau, 0.05).unwrap();
    let v = plant.joint_limit_violations();
    assert!(v.iter().any(|v| v.joint == 2 && v.amount > 0.0), "{v:?}");
}

// ---- 3. wrong results reported as success -------------------------------------------------------

#[test]
fn waypoints_outside_the_run_are_refused_or_reported() {
    expect_err(blasting(|s| s.replacen("time = 1.0", "time = -1.0", 1)), &["field `waypoints[0].time`", "-1 s", ">= 0"]);
    expect_err(blasting(|s| s.replace("duration = 10.0", "duration = 0.5")), &["field `timing.duration`", "before the task starts moving"]);
    // Ending before the last waypoint is allowed (a shortened run) and said.
    let cut = blasting(short).unwrap();
    assert_eq!(cut.cut_short(), Some(7.0));
    assert_eq!(blasting(|s| s).unwrap().cut_short(), None);
}

#[test]
fn start_fields_that_would_be_ignored_are_refused() {
    let with_q = |s: String| s.replace("position = [0.65, -0.15, 0.15]", "q = [0.0, 0.5, 0.5, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]");
    expect_err(blasting(with_q), &["field `start.rpy`", "ignored"]);
    expect_err(blasting(|s| with_q(s).replace("rpy = [0.0, 1.5707963267948966, 0.0]\n", "")), &["field `start.seed`", "ignored"]);
}

#[test]
fn the_control_rate_must_keep_the_sampled_task_loop_stable() {
    // 1e-9 Hz for 1e9 s: one step, refused (it used to end 254,009 rad past the limits, reported as 0 mm).
    expect_err(
        blasting(|s| {
            s.replace("duration = 10.0", "duration = 1e9")
                .replace("control_rate = 1000.0", "control_rate = 1e-9")
                .replace("plant_rate = 2000.0", "plant_rate = 1e-9")
                .replace("record_rate = 100.0", "record_rate = 1e-9")
        }),
        &["field `timing.control_rate`", "too slow", "20.0000 Hz"],
    );
    expect_err(
        blasting(|s| {
            s.replace("control_rate = 1000.0", "control_rate = 1.0")
                .replace("plant_rate = 2000.0", "plant_rate = 1.0")
                .replace("record_rate = 100.0", "record_rate = 1.0")
        }),
        &["field `timing.control_rate`", "axis x"],
    );
    // The bound min(2/kd, 2 kd/kp) is the Jury edge of e[k+1] = A e[k]: check the spectral radius.
    let s = blasting(short).unwrap();
    let (kp, kd) = (s.params.kp[0], s.params.kd[0]);
    let bound = (2.0 / kd).min(2.0 * kd / kp);
    let radius = |t: f64| {
        // State [e, ed]; the ZOH input -kp e - kd ed over a period t.
        let a = Matrix2::new(1.0 - kp * t * t / 2.0, t - kd * t * t / 2.0, -kp * t, 1.0 - kd * t);
        a.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
    };
    assert!(radius(bound * 0.99) < 1.0 && radius(bound * 1.01) > 1.0, "{} {}", radius(bound * 0.99), radius(bound * 1.01));
    let mut params = s.params.clone();
    assert!(check_control_rate(&params, 1.01 / bound).is_ok() && check_control_rate(&params, 0.99 / bound).is_err());
    params.kd[3] = 0.0;
    assert!(check_control_rate(&params, 1000.0).is_err(), "kd = 0 makes the sampled loop unstable at any rate");
}

#[test]
fn rk4_is_refused_where_the_damping_makes_it_unstable() {
    // |R(z)| of RK4, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24: the limit is where it crosses 1.
    let r = |z: f64| 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
    assert!(r(-RK4_STABILITY_LIMIT).abs() <= 1.0 && r(-RK4_STABILITY_LIMIT - 0.005).abs() > 1.0);
    let rk4 = |s: String| s.replace("integrator = \"semi-implicit-euler\"", "integrator = \"rk4\"");
    let e = expect_err(blasting(|s| rk4(short(s))), &["field `timing.integrator`", "M_ii / D_ii", "h lambda = 1.9", "semi-implicit-euler"]);
    // The suggested rate is accepted and runs as well as the default integrator: no violations,
    // sub-millimetre tracking (the refused 2 kHz run ended 21.8 mm off).
    let at = e.find("plant_rate >= ").unwrap() + "plant_rate >= ".len();
    let rate: f64 = e[at..].split(' ').next().unwrap().parse().unwrap();
    assert!(rate > 2000.0 && rate < 4000.0 * RK4_STEP_LIMIT, "{rate}");
    let multiple = (rate / 1000.0).ceil() * 1000.0;
    let ok = blasting(|s| rk4(short(s)).replace("plant_rate = 2000.0", &format!("plant_rate = {multiple:.1}"))).unwrap();
    let summary = simulate(&ok, Method::Proposed, |_| {}).unwrap().summary;
    assert!(summary.max_position_error_m < 1e-3 && summary.joint_limit_violations.is_empty(), "{summary:?}");
}

#[test]
fn impossible_scenarios_fail_with_step_joint_and_cause() {
    let huge = blasting(|s| short(s).replace("force = [0.0, 0.0, 30.0]", "force = [0.0, 0.0, 1e5]")).unwrap();
    let e = simulate(&huge, Method::Proposed, |_| {}).unwrap_err().to_string();
    assert!(e.contains("at step") && e.contains("likely cause") && e.contains("the load exceeds the joint torques"), "{e}");
    // An unreachable waypoint is refused at load (it used to run, 2 m off, as a success).
    expect_err(
        blasting(|s| s.replace("offset = [0.0, 0.30, 0.0]", "offset = [0.0, 3.0, 0.0]")),
        &["field `waypoints[1]`", "beyond the arm's reach"],
    );
}

// ---- 5. errors name the field the user wrote ---------------------------------------------------

#[test]
fn every_controller_field_is_named_with_its_value() {
    let cases: [(&str, &str, &[&str]); 7] = [
        ("dls_threshold = 0.04", "dls_threshold = -0.04", &["field `controller.dls_threshold`", "-0.04"]),
        ("dls_max = 0.01", "dls_max = -1.0", &["field `controller.dls_max`", "-1"]),
        ("alpha1_fr2 = -4.0", "alpha1_fr2 = inf", &["field `controller.alpha1_fr2`", "inf"]),
        ("kd = [40.0, 40.0, 40.0", "kd = [40.0, 40.0, -40.0", &["field `controller.kd`", "axis z", "-40"]),
        ("beta = 2.0", "beta = nan", &["field `controller.beta`", "NaN"]),
        ("virtual_inertia = 1e-4", "virtual_inertia = 0.0", &["field `controller.virtual_inertia`", "> 0"]),
        ("task_frame = \"virtual_ee\"", "task_frame = \"base_link\"", &["field `task_frame`", "no moving joint"]),
    ];
    for (from, to, parts) in cases {
        expect_err(blasting(|s| s.replace(from, to)), parts);
    }
    expect_err(blasting(|s| s.replace("seed = [-0.4706", "seed = [nan")), &["field `start.seed`", "entry 0 (joint1) is NaN"]);
}

// ---- 6. minor ----------------------------------------------------------------------------------

#[test]
fn a_symlinked_scenario_finds_the_robot_beside_its_target() {
    let dir = brace_testkit::TempDir::new("hardening-link");
    let link = dir.join("linked.toml");
    std::os::unix::fs::symlink(scenario_path("blasting-b"), &link).unwrap();
    let s = Scenario::load(&link).unwrap();
    assert_eq!(s.model.nv(), 9);
}

#[test]
fn one_plant_advance_is_bounded_too() {
    // The FMU and the service advance the plant by a caller's step: a huge or NaN one is refused
    // instead of looping for hours or integrating NaN.
    let model = common::arm6();
    let wrench = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::zeros());
    let q = [0.1, 0.2, 0.3, 0.1, 0.2, 0.1];
    let mut plant = Plant::new(&model, &q, &[0.0; 6], wrench, Integrator::SemiImplicitEuler, 1000.0).unwrap();
    let tau = nalgebra::DVector::zeros(6);
    let e = plant.advance(&model, &tau, 1e9).unwrap_err().to_string();
    assert!(e.contains("plant steps in one advance") && e.contains("1e12"), "{e}");
    assert!(plant.advance(&model, &tau, f64::NAN).is_err());
    assert!(plant.advance(&model, &tau, -1.0).is_err());
    assert_eq!(plant.q.as_slice(), &q, "a refused advance leaves the state as it was");
}

#[test]
fn huge_and_tiny_numbers_are_quoted_in_exponent_form() {
    use brace_control::limits::num;
    assert_eq!(num(0.25), "0.25");
    assert_eq!(num(-450.0), "-450");
    assert_eq!(num(1e308), "1e308");
    assert_eq!(num(-1e-300), "-1e-300");
    assert_eq!(num(f64::NAN), "NaN");
    // A tunable set to 1e308 is refused in a message of a line, not 309 digits.
    let s = brace_control::scenario::Scenario::load(format!("{}/../robots/scenarios/heavy-lift.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut rt = brace_control::runtime::Runtime::new(
        &s.controller_setup(),
        brace_control::runtime::RuntimeOptions::new(brace_control::controllers::Method::Proposed),
    )
    .unwrap();
    let e = rt.set_tunable("kp.x", 1e308).unwrap_err().to_string();
    assert!(e.contains("1e308") && e.len() < 120, "{e}");
}
