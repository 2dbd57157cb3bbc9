//! Scenario files: ours load, and a bad one gets an error naming the field and the expected form.

use brace_control::scenario::Scenario;
use std::path::Path;

fn scenario_dir() -> String {
    format!("{}/../robots/scenarios", env!("CARGO_MANIFEST_DIR"))
}

fn load_variant(edit: impl Fn(String) -> String) -> Result<Scenario, String> {
    let path = format!("{}/blasting-b.toml", scenario_dir());
    let text = edit(std::fs::read_to_string(&path).unwrap());
    Scenario::from_str(&text, Path::new(&path)).map_err(|e| e.to_string())
}

#[test]
fn shipped_scenarios_load() {
    for name in ["heavy-lift", "blasting-a", "blasting-b"] {
        let s = Scenario::load(format!("{}/{name}.toml", scenario_dir())).unwrap();
        assert_eq!(s.name, name);
        // Each task returns to its start pose (case 2) or ends 700 mm away (case 1).
        let w = s.trajectory.waypoints();
        let travel = (w.last().unwrap().position - w[0].position).norm();
        if name == "heavy-lift" {
            assert!((travel - 0.70).abs() < 1e-9, "{travel}");
            // Table 2's alpha1_fr2 = -10 divided by F_R^2 = 60^2.
            assert!((s.params.alpha1 - (-10.0 / 3600.0)).abs() < 1e-15);
            // A of eq. (28): (80 / tau_max)^2 on right_j0-j3, 1 on the wrist (heavy-lift.toml says why).
            match &s.params.torque_weight {
                brace_control::TorqueWeight::Diagonal(a) => assert_eq!(a.as_slice(), &[1.0, 1.0, 4.0, 4.0, 1.0, 1.0, 1.0]),
                other => panic!("expected a diagonal A, got {other:?}"),
            }
        } else {
            assert!(travel < 1e-12);
            assert!((s.params.alpha1 - (-4.0 / 900.0)).abs() < 1e-15);
            assert!(s.model.has_virtual_joints());
        }
        assert!(s.trajectory.end_time() < s.duration);
    }
}

#[test]
fn the_two_blasting_starts_differ_only_in_configuration() {
    let a = Scenario::load(format!("{}/blasting-a.toml", scenario_dir())).unwrap();
    let b = Scenario::load(format!("{}/blasting-b.toml", scenario_dir())).unwrap();
    assert!(a.q0.iter().zip(&b.q0).any(|(x, y)| (x - y).abs() > 0.1));
    let (wa, wb) = (a.trajectory.waypoints(), b.trajectory.waypoints());
    for (x, y) in wa.iter().zip(wb) {
        assert!((x.position - y.position).norm() < 1e-9, "same task from both starts");
    }
}

#[test]
fn bad_scenarios_name_the_field_and_the_expected_form() {
    type Edit = Box<dyn Fn(String) -> String>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|s| s.replace("duration = 10.0", "duration = \"ten\"")), "duration"),
        (Box::new(|s| s.replace("duration = 10.0", "duration = -1.0")), "field `timing.duration`: expected a positive number"),
        (Box::new(|s| s.replace("plant_rate = 2000.0", "plant_rate = 1500.0")), "field `timing.plant_rate`: expected a whole multiple"),
        (
            Box::new(|s| s.replace("integrator = \"semi-implicit-euler\"", "integrator = \"euler\"")),
            "field `timing.integrator`: unknown value \"euler\", expected \"semi-implicit-euler\" or \"rk4\"",
        ),
        (Box::new(|s| s.replace("axes = \"frame6\"", "axes = \"frame66\"")), "field `wrench.axes`: no frame named 'frame66'"),
        (
            Box::new(|s| s.replace("force = [0.0, 0.0, 30.0]", "force = [0.0, 30.0]")),
            "field `wrench.force`: expected 3 numbers [fx, fy, fz] (N), got 2",
        ),
        (
            Box::new(|s| s.replace("kp = [", "kp = [1.0, ")),
            "field `controller.kp`: expected 6 numbers [x, y, z, rx, ry, rz] (1/s^2), got 7",
        ),
        (Box::new(|s| s.replace("offset = [0.0, 0.30, 0.0]", "offset = [0.0, 0.30]")), "field `waypoints[1].offset`: expected 3 numbers"),
        (
            Box::new(|s| s.replace("torque_weight = \"identity\"", "torque_weight = \"heavy\"")),
            "field `controller.torque_weight`: unknown value \"heavy\", expected \"identity\", \"capacity\" or a list of one weight per joint",
        ),
        (
            Box::new(|s| s.replace("torque_weight = \"identity\"", "torque_weight = 3.0")),
            "expected \"identity\", \"capacity\" or a list of one weight per joint (at `torque_weight = 3.0`)",
        ),
        (
            Box::new(|s| s.replace("torque_weight = \"identity\"", "torque_weight = [1.0, 2.0]")),
            "field `controller.torque_weight`: expected 9 weights (one per joint), got 2",
        ),
        (
            Box::new(|s| s.replace("torque_weight = \"identity\"", "torque_weight = [1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0]")),
            "field `controller.torque_weight`: weight of joint 'joint4' must be finite and > 0, got 0",
        ),
        (
            Box::new(|s| s.replace("null_space_gain = 5.0", "null_space_gain = 5.0\nnull_space_gian = 1.0")),
            "unknown field `null_space_gian`",
        ),
        (Box::new(|s| s.replace("time = 4.0", "time = 2.5")), "waypoint 2: time 2.5 s must be later"),
        (
            Box::new(|s| {
                s.replace("seed = [-0.4706, -0.4891, -0.3188, 2.5281, -0.9926, -0.3794, -2.7639, -0.0854, 0.4109]", "seed = [0.0, 0.0]")
            }),
            "field `start.seed`: has 2 values, expected 9",
        ),
        (
            Box::new(|s| s.replace("position = [0.65, -0.15, 0.15]", "position = [3.0, 0.0, 0.15]")),
            "field `start.position`: inverse kinematics did not converge",
        ),
        (Box::new(|s| s.replace("robot = \"../arm6-ball.urdf\"", "robot = \"../nope.urdf\"")), "nope.urdf"),
        (Box::new(|s| s.replace("joint_limit_gamma = 1.0", "joint_limit_gamma = 0.0")), "joint_limit_gamma"),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_switch = \"soft\"")),
            "field `controller.limit_switch`: unknown value \"soft\", expected \"smooth\" or \"literal\"",
        ),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_switch = 1")),
            "invalid type: integer `1`, expected \"smooth\" or \"literal\" (at `limit_switch = 1`)",
        ),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_blend_time = 0.0")),
            "field `controller.limit_blend_time`: expected a finite number > 0, got 0",
        ),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nnull_space_integral_gain = -1.0")),
            "field `controller.null_space_integral_gain`: expected a finite number >= 0, got -1",
        ),
        (Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_guard_band = 0.2")), "field `controller.limit_guard_speed`: missing"),
        (Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_guard_speed = 1.0")), "field `controller.limit_guard_band`: missing"),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_guard_band = -0.1\nlimit_guard_speed = 1.0")),
            "field `controller.limit_guard_band`: expected a finite number > 0, got -0.1",
        ),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\nlimit_guard_band = 0.2\nlimit_guard_speed = 0.0")),
            "field `controller.limit_guard_speed`: expected a finite number > 0, got 0",
        ),
        (
            Box::new(|s| s.replace("beta = 2.0", "beta = 2.0\npayload_model = \"mass\"")),
            "field `controller.payload_model`: unknown value \"mass\", expected \"wrench\" or \"inertia\"",
        ),
        (
            Box::new(|s| s.replace("[start]", "[payload]\nframe = \"frame6\"\nmass = 1.0\ninertia = [0.01, 0.01]\n\n[start]")),
            "field `payload.inertia`: expected 6 numbers",
        ),
        (
            Box::new(|s| {
                s.replace(
                    "[start]",
                    "[payload]\nframe = \"virtual_ee\"\nmass = 1.0\ninertia = [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]\n\n[start]",
                )
            }),
            "field `payload.frame`: 'virtual_ee' is moved by virtual joint",
        ),
    ];
    for (edit, expected) in cases {
        let err = load_variant(edit).err().unwrap_or_else(|| panic!("expected an error containing {expected:?}"));
        assert!(err.contains(expected), "error {err:?} does not contain {expected:?}");
        assert!(err.contains("blasting-b.toml"), "error {err:?} does not name the file");
    }
}

#[test]
fn options_beyond_the_paper_load_and_take_effect() {
    use brace_control::controllers::Method;
    use brace_control::simulation::simulate;
    use brace_control::TorqueWeight;
    let short = |s: String| s.replace("duration = 10.0", "duration = 1.5");
    // A = diag(1 / tau_max^2) on the real joints, 1 on the virtual ones.
    let capacity = load_variant(|s| short(s).replace("torque_weight = \"identity\"", "torque_weight = \"capacity\"")).unwrap();
    match &capacity.params.torque_weight {
        TorqueWeight::Diagonal(a) => {
            let expected = [1.0 / 100.0, 1.0 / 400.0, 1.0 / 144.0, 1.0 / 25.0, 1.0 / 144.0, 1.0 / 25.0, 1.0, 1.0, 1.0];
            for (got, want) in a.iter().zip(expected) {
                assert!((got - want).abs() < 1e-15);
            }
        }
        other => panic!("expected a diagonal A, got {other:?}"),
    }
    // A per-joint list is A = diag(list).
    let listed =
        load_variant(|s| short(s).replace("torque_weight = \"identity\"", "torque_weight = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]"))
            .unwrap();
    match &listed.params.torque_weight {
        TorqueWeight::Diagonal(a) => assert_eq!(a.as_slice(), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]),
        other => panic!("expected a diagonal A, got {other:?}"),
    }
    let adaptive = load_variant(|s| short(s).replace("alpha2 = 0.0", "alpha2 = 0.5\nadaptive_alphas = true")).unwrap();
    assert!(adaptive.params.adaptive_alphas);
    let plain = load_variant(short).unwrap();
    let run = |s: &Scenario| simulate(s, Method::Proposed, |_| {}).unwrap().summary;
    let (base, cap, adapt) = (run(&plain), run(&capacity), run(&adaptive));
    for s in [&base, &cap, &adapt] {
        assert!(s.mean_sum_abs_tau.is_finite() && s.max_position_error_m < 1e-3);
    }
    assert_ne!(base.mean_sum_abs_tau, cap.mean_sum_abs_tau, "A = capacity changed nothing");
    assert_ne!(base.mean_sum_abs_tau, adapt.mean_sum_abs_tau, "adaptive alphas changed nothing");
    // The literal eq. (34) switch loads and changes the run; the smooth one is the default.
    let literal = load_variant(|s| short(s).replace("beta = 2.0", "beta = 2.0\nlimit_switch = \"literal\"")).unwrap();
    assert_eq!(literal.params.limit_switch, brace_control::controllers::LimitSwitch::Literal);
    assert_eq!(plain.params.limit_switch, brace_control::controllers::LimitSwitch::Smooth);
    assert_eq!(plain.params.limit_blend_time, 0.05);
    assert_eq!(plain.params.limit_guard, None);
    let guarded = load_variant(|s| short(s).replace("beta = 2.0", "beta = 2.0\nlimit_guard_band = 0.25\nlimit_guard_speed = 1.0")).unwrap();
    assert_eq!(guarded.params.limit_guard, Some(brace_control::controllers::LimitGuard { band: 0.25, speed: 1.0 }));
    assert_eq!(plain.params.null_space_integral_gain, 0.0);
    let integral = load_variant(|s| short(s).replace("beta = 2.0", "beta = 2.0\nnull_space_integral_gain = 25.0")).unwrap();
    assert_eq!(integral.params.null_space_integral_gain, 25.0);
    assert_ne!(base.mean_sum_abs_tau, run(&integral).mean_sum_abs_tau, "the null-space integral changed nothing");
    let slow = load_variant(|s| short(s).replace("beta = 2.0", "beta = 2.0\nlimit_blend_time = 0.2")).unwrap();
    assert_eq!(slow.params.limit_switch, brace_control::controllers::LimitSwitch::Smooth);
    assert_eq!(slow.params.limit_blend_time, 0.2);
    let (lit, sl) = (run(&literal), run(&slow));
    assert_ne!(base.mean_sum_abs_tau, lit.mean_sum_abs_tau, "the literal switch changed nothing");
    assert_ne!(base.mean_sum_abs_tau, sl.mean_sum_abs_tau, "the blend time changed nothing");
}
