//! The paper's two case studies on our scenario files, run end to end on the built-in plant, with
//! the results docs/method.md reports. Release builds only (scripts/test.sh runs them so): a
//! debug build takes minutes.

use brace_control::controllers::Method;
use brace_control::ik::inverse_kinematics;
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate, simulate_with, Summary};
use brace_control::torque_rate::TORQUE_RATE_LIMIT;
use brace_control::{forward_kinematics, frame_pose, Data};
use std::collections::HashMap;

fn scenario(name: &str) -> Scenario {
    Scenario::load(format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn run_all(s: &Scenario) -> HashMap<Method, Summary> {
    Method::ALL.into_iter().map(|m| (m, simulate(s, m, |_| {}).unwrap_or_else(|e| panic!("{}: {e}", s.name)).summary)).collect()
}

fn ratio(results: &HashMap<Method, Summary>, m: Method) -> f64 {
    results[&m].mean_sum_abs_tau / results[&Method::MkeDamped].mean_sum_abs_tau
}

/// Every run: finite, tracked to 1 mm and 0.5 degree, bounded null-space velocity.
fn check_every_run(name: &str, results: &HashMap<Method, Summary>) {
    for (m, s) in results {
        assert!(s.mean_sum_abs_tau.is_finite() && s.peak_abs_tau.iter().all(|t| t.is_finite()), "{name} {m}: not finite");
        assert!(s.max_position_error_m < 1e-3, "{name} {m}: position error {} m", s.max_position_error_m);
        assert!(s.max_orientation_error_rad < 0.5f64.to_radians(), "{name} {m}: orientation error {} rad", s.max_orientation_error_rad);
        assert!(s.max_null_space_velocity < 10.0, "{name} {m}: null-space velocity {}", s.max_null_space_velocity);
    }
}

/// The commands a real arm accepts: every method's torque rate at most 1000 N m/s on
/// every joint (libfranka's cap), the proposed methods' at most max(200 N m/s, 4 x mke-damped's).
/// The meter sees every control step, whatever the record rate.
fn check_torque_rates(name: &str, results: &HashMap<Method, Summary>) {
    let baseline = results[&Method::MkeDamped].max_torque_rate;
    for (m, s) in results {
        assert!(s.max_torque_rate.is_finite() && s.max_torque_rate > 0.0, "{name} {m}: rate {}", s.max_torque_rate);
        assert!(
            s.max_torque_rate <= TORQUE_RATE_LIMIT,
            "{name} {m}: {} N m/s at {:?} t = {:?} ({} steps over)",
            s.max_torque_rate,
            s.max_torque_rate_joint,
            s.max_torque_rate_time,
            s.torque_rate_steps_over_limit
        );
        assert_eq!(s.torque_rate_steps_over_limit, 0, "{name} {m}");
        let peak_of_joints = s.peak_torque_rate.iter().copied().fold(0.0, f64::max);
        assert_eq!(peak_of_joints, s.max_torque_rate, "{name} {m}: per-joint peaks disagree with the maximum");
    }
    let bound = 200f64.max(4.0 * baseline);
    for m in [Method::Proposed, Method::ProposedDescent] {
        let s = &results[&m];
        assert!(
            s.max_torque_rate <= bound,
            "{name} {m}: {} N m/s at {:?} t = {:?}, bound {bound} (mke-damped {baseline})",
            s.max_torque_rate,
            s.max_torque_rate_joint,
            s.max_torque_rate_time
        );
    }
}

fn excess(s: &Summary, joint: &str) -> f64 {
    s.torque_limit_violations.iter().find(|v| v.joint == joint).map_or(0.0, |v| v.amount)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn blasting_from_a_poor_start() {
    let s = scenario("blasting-b");
    let r = run_all(&s);
    check_every_run("blasting-b", &r);
    check_torque_rates("blasting-b", &r);
    let proposed = &r[&Method::Proposed];
    assert!(proposed.joint_limit_violations.is_empty(), "{:?}", proposed.joint_limit_violations);
    assert!(ratio(&r, Method::Proposed) <= 0.75, "proposed / mke-damped = {}", ratio(&r, Method::Proposed));
    assert!(proposed.final_sum_abs_tau < proposed.initial_sum_abs_tau);
    // The baseline breaks the virtual ball joint's +-30 degree limit.
    assert!(r[&Method::MkeDamped].joint_limit_violations.iter().any(|v| v.joint == "virtual_joint8"));
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn blasting_from_a_favourable_start() {
    let s = scenario("blasting-a");
    let r = run_all(&s);
    check_every_run("blasting-a", &r);
    check_torque_rates("blasting-a", &r);
    assert!(r[&Method::Proposed].joint_limit_violations.is_empty());
    assert!(ratio(&r, Method::Proposed) <= 1.0, "proposed / mke-damped = {}", ratio(&r, Method::Proposed));
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn heavy_lift() {
    let s = scenario("heavy-lift");
    let r = run_all(&s);
    check_every_run("heavy-lift", &r);
    check_torque_rates("heavy-lift", &r);
    let best = &r[&Method::ProposedDescent];
    assert!(ratio(&r, Method::ProposedDescent) <= 0.9, "proposed-descent / mke-damped = {}", ratio(&r, Method::ProposedDescent));
    assert!(best.joint_limit_violations.is_empty(), "{:?}", best.joint_limit_violations);
    // right_j4 cannot hold the tool-down load within 9 N m under any method; ours is no worse.
    for m in Method::ALL {
        assert!(excess(&r[&m], "right_j4") > 0.0, "{m}: right_j4 expected over its limit");
    }
    assert!(excess(best, "right_j4") <= excess(&r[&Method::MkeDamped], "right_j4"));
    assert!(best.torque_limit_violations.iter().all(|v| v.joint == "right_j4"), "{:?}", best.torque_limit_violations);
}

/// From 64 random configurations at the blasting start pose, `proposed` never leaves the joint limits.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn blasting_proposed_respects_joint_limits_from_random_starts() {
    let base = scenario("blasting-b");
    let model = &base.model;
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &base.q0).unwrap();
    let pose = frame_pose(model, &data, model.tip);
    let mut state = 0x5eed_u64;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut runs = 0;
    let mut attempts = 0;
    while runs < 64 && attempts < 1000 {
        attempts += 1;
        let seed: Vec<f64> = model
            .joints
            .iter()
            .map(|j| {
                let (lo, hi) = (j.limits.lower.max(-3.0), j.limits.upper.min(3.0));
                lo + (hi - lo) * next()
            })
            .collect();
        let Ok(q0) = inverse_kinematics(model, model.tip, &pose.translation, &pose.rotation, &seed) else { continue };
        // Start strictly inside the limits (IK clamps onto them).
        if model
            .joints
            .iter()
            .zip(&q0)
            .any(|(j, q)| (q - j.limits.lower).min(j.limits.upper - q) < 0.02 * (j.limits.upper - j.limits.lower).min(2.0))
        {
            continue;
        }
        let mut s = base.clone();
        s.q0 = q0;
        let summary = simulate(&s, Method::Proposed, |_| {}).unwrap().summary;
        assert!(summary.joint_limit_violations.is_empty(), "run {runs}: {:?} from q0 = {:?}", summary.joint_limit_violations, s.q0);
        runs += 1;
    }
    assert_eq!(runs, 64, "only {runs} usable starts in {attempts} attempts");
}

/// A shipped scenario with text replacements (each must apply).
fn variant(name: &str, edits: &[(&str, &str)]) -> Scenario {
    let path = format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (old, new) in edits {
        assert!(text.contains(old), "{name}: no '{old}' to replace");
        text = text.replace(old, new);
    }
    Scenario::from_str(&text, std::path::Path::new(&path)).unwrap_or_else(|e| panic!("{name} {edits:?}: {e}"))
}

/// The torque-rate bounds and the proposed methods' limits and tracking hold beyond the shipped
/// files: other forces, lift heights, rectangles and wall distances.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn variants_keep_torque_rates_limits_and_tracking() {
    let force_30 = "force = [0.0, 0.0, 30.0]";
    let rect = [
        ("offset = [0.0, 0.30, 0.0]", "offset = [0.0, 0.40, 0.0]"),
        ("offset = [0.0, 0.30, 0.15]", "offset = [0.0, 0.40, 0.20]"),
        ("offset = [0.0, 0.0, 0.15]", "offset = [0.0, 0.0, 0.20]"),
    ];
    let small = [
        ("offset = [0.0, 0.30, 0.0]", "offset = [0.0, 0.20, 0.0]"),
        ("offset = [0.0, 0.30, 0.15]", "offset = [0.0, 0.20, 0.10]"),
        ("offset = [0.0, 0.0, 0.15]", "offset = [0.0, 0.0, 0.10]"),
    ];
    let wall = |x: &'static str| [("position = [0.65, -0.15, 0.15]", x)];
    let mut cases: Vec<(String, Scenario)> = Vec::new();
    for start in ["blasting-a", "blasting-b"] {
        cases.push((format!("{start} 20 N"), variant(start, &[(force_30, "force = [0.0, 0.0, 20.0]")])));
        cases.push((format!("{start} 45 N"), variant(start, &[(force_30, "force = [0.0, 0.0, 45.0]")])));
        cases.push((format!("{start} 400 x 200 mm"), variant(start, &rect)));
        cases.push((format!("{start} 200 x 100 mm"), variant(start, &small)));
        cases.push((format!("{start} wall 0.60 m"), variant(start, &wall("position = [0.60, -0.15, 0.15]"))));
        cases.push((format!("{start} wall 0.70 m"), variant(start, &wall("position = [0.70, -0.15, 0.15]"))));
    }
    let force_60 = "force = [0.0, 0.0, 60.0]";
    for f in [40, 50, 70, 80] {
        cases.push((format!("heavy-lift {f} N"), variant("heavy-lift", &[(force_60, format!("force = [0.0, 0.0, {f}.0]").as_str())])));
    }
    for lift in ["0.50", "0.60"] {
        let up = format!("offset = [0.0, 0.0, {lift}]");
        let across = format!("offset = [0.0, 0.70, {lift}]");
        cases.push((
            format!("heavy-lift {lift} m lift"),
            variant("heavy-lift", &[("offset = [0.0, 0.0, 0.65]", up.as_str()), ("offset = [0.0, 0.70, 0.65]", across.as_str())]),
        ));
    }
    cases.push((
        "heavy-lift 0.60 m sideways".into(),
        variant(
            "heavy-lift",
            &[("offset = [0.0, 0.70, 0.65]", "offset = [0.0, 0.60, 0.65]"), ("offset = [0.0, 0.70, 0.0]", "offset = [0.0, 0.60, 0.0]")],
        ),
    ));
    for (name, s) in &cases {
        let r = run_all(s);
        check_torque_rates(name, &r);
        for m in [Method::Proposed, Method::ProposedDescent] {
            let p = &r[&m];
            assert!(p.joint_limit_violations.is_empty(), "{name} {m}: {:?}", p.joint_limit_violations);
            assert!(p.max_position_error_m < 1e-3 && p.max_orientation_error_rad < 0.5f64.to_radians(), "{name} {m}: tracking");
        }
        let best = ratio(&r, Method::Proposed).min(ratio(&r, Method::ProposedDescent));
        if name.starts_with("blasting-b") {
            assert!(best <= 0.75, "{name}: best proposed / mke-damped = {best}");
        } else if name.starts_with("blasting-a") {
            assert!(best <= 1.0, "{name}: best proposed / mke-damped = {best}");
        } else {
            assert!(best <= 0.9, "{name}: best proposed / mke-damped = {best}");
        }
    }
}

/// heavy-lift-payload (6.1 kg body in the plant, 59.8 N) with the controller's weight estimate
/// `F_R` wrong, 40 to 80 N, and with other body masses (`F_R = m g`): every method within the
/// torque-rate bounds, finite torques, no joint-limit violation by the proposed methods. The
/// shipped null-space integral (`null_space_integral_gain`) is what holds 55 N and 70 N: without
/// it (the guard alone) `proposed` runs away at 55 N and `proposed-descent` drives right_j1 past
/// its limit at 70 N; without the integral and the guard 50 N already loses the arm
/// (docs/method.md, "A wrong weight estimate").
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn payload_weight_errors_and_masses_keep_rates_and_limits() {
    let force_60 = "force = [0.0, 0.0, 60.0]";
    let integral = "null_space_integral_gain = 100.0\n";
    let guard = "limit_guard_band = 0.25\nlimit_guard_speed = 1.0\n";
    let mut cases: Vec<(String, Scenario)> = Vec::new();
    for f in [40, 50, 55, 65, 70, 80] {
        cases.push((
            format!("heavy-lift-payload F_R {f} N"),
            variant("heavy-lift-payload", &[(force_60, format!("force = [0.0, 0.0, {f}.0]").as_str())]),
        ));
    }
    for (mass, weight) in [("3.0", "29.43"), ("8.0", "78.48"), ("10.0", "98.1")] {
        let m = format!("mass = {mass}");
        let f = format!("force = [0.0, 0.0, {weight}]");
        cases.push((
            format!("heavy-lift-payload {mass} kg"),
            variant("heavy-lift-payload", &[("mass = 6.1", m.as_str()), (force_60, f.as_str())]),
        ));
    }
    // The defects this test guards against, each run as it was diagnosed.
    let lost = |f: &str, edits: &[(&str, &str)], m: Method| {
        let force = format!("force = [0.0, 0.0, {f}]");
        let mut all = vec![(force_60, force.as_str())];
        all.extend_from_slice(edits);
        simulate(&variant("heavy-lift-payload", &all), m, |_| {}).unwrap().summary
    };
    let s = lost("50.0", &[(integral, ""), (guard, "")], Method::ProposedDescent);
    assert!(
        !s.joint_limit_violations.is_empty() && s.max_torque_rate > TORQUE_RATE_LIMIT,
        "50 N, neither: {:?}, {} N m/s",
        s.joint_limit_violations,
        s.max_torque_rate
    );
    let s = lost("55.0", &[(integral, "")], Method::Proposed);
    assert!(s.max_torque_rate > TORQUE_RATE_LIMIT, "55 N, guard only: proposed {} N m/s", s.max_torque_rate);
    let s = lost("70.0", &[(integral, "")], Method::ProposedDescent);
    assert!(
        s.joint_limit_violations.iter().any(|v| v.joint == "right_j1"),
        "70 N, guard only: proposed-descent {:?}",
        s.joint_limit_violations
    );
    for (name, s) in &cases {
        let r = run_all(s);
        check_torque_rates(name, &r);
        for m in [Method::Proposed, Method::ProposedDescent] {
            let p = &r[&m];
            assert!(p.mean_sum_abs_tau.is_finite() && p.peak_abs_tau.iter().all(|t| t.is_finite()), "{name} {m}: not finite");
            assert!(p.joint_limit_violations.is_empty(), "{name} {m}: {:?}", p.joint_limit_violations);
            // No runaway: the tracking stays at the level the weight error itself causes (mke-damped's).
            let base = &r[&Method::MkeDamped];
            assert!(
                p.max_position_error_m < 1.5 * base.max_position_error_m + 2e-3,
                "{name} {m}: {} m vs {} m",
                p.max_position_error_m,
                base.max_position_error_m
            );
        }
        // proposed-descent still beats mke-damped under the wrong estimate.
        assert!(
            ratio(&r, Method::ProposedDescent) < 0.95,
            "{name}: proposed-descent / mke-damped = {}",
            ratio(&r, Method::ProposedDescent)
        );
    }
}

/// The null-space integral (`null_space_integral_gain`, beyond the paper) against a wrong load
/// estimate: the controller's `F_R` 20% below the force the plant applies. Without the integral
/// the self-motion drifts from the path it takes with the exact estimate (the velocity loop of
/// eq. 18 settles at a steady error); with it the joints stay several times closer to that path.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn the_null_space_integral_holds_the_self_motion_against_a_wrong_load_estimate() {
    let short = ("duration = 10.0", "duration = 1.5");
    let exact = variant("blasting-b", &[short]);
    let final_q = |s: &Scenario| simulate(s, Method::ProposedDescent, |_| {}).unwrap().records.last().unwrap().q.clone();
    let wrong = |gain: f64| {
        let integral = format!("beta = 2.0\nnull_space_integral_gain = {gain}");
        let mut s = variant("blasting-b", &[short, ("beta = 2.0", integral.as_str())]);
        // The plant keeps the true force (scenario.plant_wrench). alpha_1 is rescaled as the
        // scenario's alpha1_fr2 / |F_R|^2 would be, so the desired self-motion (26) is the exact
        // estimate's (grad h grows with |F_R|^2): only the torque is wrong.
        s.params.wrench.force *= 0.8;
        s.params.alpha1 /= 0.64;
        s
    };
    let reference = final_q(&exact);
    let drift = |s: &Scenario| final_q(s).iter().zip(&reference).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
    // 2.1 rad without, 0.36 rad with K_I = 100 (0.64, 0.46 at K_I = 25, 50), after 1.5 s.
    let (without, with) = (drift(&wrong(0.0)), drift(&wrong(100.0)));
    assert!(
        without > 1.0 && with < 0.25 * without,
        "drift from the exact-estimate run: {without} rad without, {with} rad with the integral"
    );
}

/// Why heavy-lift.toml weights the torque cost (eq. 28, A = diag(1, 1, 4, 4, 1, 1, 1)): with
/// Table 2's A = I the 500 mm lift misses the 0.9 torque ratio (0.92) although proposed-descent
/// cuts `h` there as much as on the shipped 650 mm lift; the L2 cost lets the descent shift torque
/// from right_j1 onto right_j2 and right_j3, which does not lower `sum |tau|`. Weighting the
/// 40 N m joints by (80 / 40)^2 reaches <= 0.9 (docs/method.md, "Heavy-lift variants").
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn the_short_lift_needs_the_capacity_weighted_torque_cost() {
    let lower = [("offset = [0.0, 0.0, 0.65]", "offset = [0.0, 0.0, 0.50]"), ("offset = [0.0, 0.70, 0.65]", "offset = [0.0, 0.70, 0.50]")];
    let identity = ("torque_weight = [1.0, 1.0, 4.0, 4.0, 1.0, 1.0, 1.0]", "torque_weight = \"identity\"");
    let ratios = |s: &Scenario| {
        let (base, best) = (simulate(s, Method::MkeDamped, |_| {}).unwrap(), simulate(s, Method::ProposedDescent, |_| {}).unwrap());
        let mean_cost = |records: &[brace_control::simulation::Record]| {
            records.iter().map(|r| r.outputs.torque_cost).sum::<f64>() / records.len() as f64
        };
        (best.summary.mean_sum_abs_tau / base.summary.mean_sum_abs_tau, mean_cost(&best.records) / mean_cost(&base.records))
    };
    let (short_identity_tau, short_identity_h) = ratios(&variant("heavy-lift", &[lower[0], lower[1], identity]));
    let (_, shipped_identity_h) = ratios(&variant("heavy-lift", &[identity]));
    let (short_weighted_tau, _) = ratios(&variant("heavy-lift", &lower));
    assert!(short_identity_tau > 0.91, "A = I, 500 mm: {short_identity_tau}");
    assert!(
        short_identity_h < 0.75 && (short_identity_h - shipped_identity_h).abs() < 0.03,
        "A = I, h ratios: 500 mm {short_identity_h}, 650 mm {shipped_identity_h}"
    );
    assert!(short_weighted_tau <= 0.9, "weighted A, 500 mm: {short_weighted_tau}");
}

/// The diagnosis of docs/method.md, pinned: with the paper's on/off eq. (34) switch the proposed
/// methods chatter on the heavy lift (torque rates far above what an arm accepts), with the
/// smooth blend (the default) they do not. The diagnosis was made with Table 2's K_N = 4,
/// alpha_1 = -10 / F_R^2 and A = I (1929 N m/s, 337 steps over); the shipped gains chatter too.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn the_literal_limit_switch_chatters_on_the_heavy_lift() {
    let literal = ("null_velocity_limit = 0.3", "null_velocity_limit = 0.3\nlimit_switch = \"literal\"");
    let table_2 = [
        ("null_space_gain = 10.0", "null_space_gain = 4.0"),
        ("torque_weight = [1.0, 1.0, 4.0, 4.0, 1.0, 1.0, 1.0]", "torque_weight = \"identity\""),
    ];
    let diagnosed = variant("heavy-lift", &[literal, table_2[0], table_2[1]]);
    let s = simulate(&diagnosed, Method::ProposedDescent, |_| {}).unwrap().summary;
    assert!(
        s.max_torque_rate > 1000.0 && s.torque_rate_steps_over_limit > 100,
        "{} N m/s, {} steps over",
        s.max_torque_rate,
        s.torque_rate_steps_over_limit
    );
    let smooth = simulate(&variant("heavy-lift", &table_2), Method::ProposedDescent, |_| {}).unwrap().summary;
    assert!(smooth.max_torque_rate < 0.1 * s.max_torque_rate, "{} vs {}", smooth.max_torque_rate, s.max_torque_rate);
    let shipped_literal = simulate(&variant("heavy-lift", &[literal]), Method::ProposedDescent, |_| {}).unwrap().summary;
    let shipped = simulate(&scenario("heavy-lift"), Method::ProposedDescent, |_| {}).unwrap().summary;
    assert!(
        shipped_literal.torque_rate_steps_over_limit > 10,
        "{} N m/s, {} steps over",
        shipped_literal.max_torque_rate,
        shipped_literal.torque_rate_steps_over_limit
    );
    assert!(
        shipped.max_torque_rate < 0.1 * shipped_literal.max_torque_rate,
        "{} vs {}",
        shipped.max_torque_rate,
        shipped_literal.max_torque_rate
    );
}

/// The heavy lift with a 6.1 kg body in the plant. With the body's inertia in the controllers'
/// model (`payload_model = "inertia"`) everything holds as on the heavy lift. With the paper's
/// model (the wrench only) the unmodelled inertia costs every method its tracking (several mm),
/// but no method runs away: torque rates within the arm's limits, the proposed methods within
/// their joint limits (before K_N = 10, proposed-descent rode right_j2 and right_j5 onto their
/// limits, put right_j4 0.5 rad past its own and reached 434689 N m/s; docs/method.md).
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn heavy_lift_with_a_payload_body() {
    let inertia = variant("heavy-lift-payload", &[("payload_model = \"wrench\"", "payload_model = \"inertia\"")]);
    let r = run_all(&inertia);
    check_every_run("heavy-lift-payload (inertia)", &r);
    check_torque_rates("heavy-lift-payload (inertia)", &r);
    let best = &r[&Method::ProposedDescent];
    assert!(ratio(&r, Method::ProposedDescent) <= 0.9, "proposed-descent / mke-damped = {}", ratio(&r, Method::ProposedDescent));
    assert!(best.joint_limit_violations.is_empty(), "{:?}", best.joint_limit_violations);

    let name = "heavy-lift-payload (paper's model)";
    let paper = run_all(&scenario("heavy-lift-payload"));
    check_torque_rates(name, &paper);
    for (m, s) in &paper {
        assert!(s.mean_sum_abs_tau.is_finite() && s.max_null_space_velocity < 10.0, "{name} {m}: |N qd| {}", s.max_null_space_velocity);
        // Bounded, not sub-millimetre: the unmodelled 6.1 kg shows as 8-11 mm and 3-5 degrees.
        assert!(s.max_position_error_m < 15e-3, "{name} {m}: position error {} m", s.max_position_error_m);
        assert!(s.max_orientation_error_rad < 6f64.to_radians(), "{name} {m}: orientation error {} rad", s.max_orientation_error_rad);
    }
    for m in [Method::Proposed, Method::ProposedDescent] {
        assert!(paper[&m].joint_limit_violations.is_empty(), "{name} {m}: {:?}", paper[&m].joint_limit_violations);
    }
    // The descent still reduces the torque against mke-damped on the same (mismatched) model.
    assert!(
        ratio(&paper, Method::ProposedDescent) < 0.95,
        "{name}: proposed-descent / mke-damped = {}",
        ratio(&paper, Method::ProposedDescent)
    );
    for m in [Method::MkeDamped, Method::Proposed] {
        let s = &paper[&m];
        assert!(
            s.max_position_error_m > 5.0 * r[&m].max_position_error_m && s.max_position_error_m > 5e-3,
            "{m}: {} m with the paper's model, {} m with the inertia",
            s.max_position_error_m,
            r[&m].max_position_error_m
        );
    }
}

/// Table 2's null-space gain K_N = 4 (with Table 2's A = I and alpha_1) loses the arm on the
/// payload body under the paper's model: the joints do not follow the limit-weighted `qd_d` of
/// eq. (24). Run without the joint-limit guard and the null-space integral, as diagnosed (both
/// act on that very drift).
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn table_2_null_space_gain_loses_the_arm_under_a_payload_model_error() {
    let slow = variant(
        "heavy-lift-payload",
        &[
            ("null_space_gain = 10.0", "null_space_gain = 4.0"),
            ("limit_guard_band = 0.25\nlimit_guard_speed = 1.0\n", ""),
            ("null_space_integral_gain = 100.0\n", ""),
            ("torque_weight = [1.0, 1.0, 4.0, 4.0, 1.0, 1.0, 1.0]", "torque_weight = \"identity\""),
        ],
    );
    let s = simulate(&slow, Method::ProposedDescent, |_| {}).unwrap().summary;
    assert!(
        !s.joint_limit_violations.is_empty() && s.max_torque_rate > TORQUE_RATE_LIMIT,
        "{:?}, {} N m/s",
        s.joint_limit_violations,
        s.max_torque_rate
    );
}

/// What every run of heavy-lift-real must give: 13 s finished, no command above an effort limit
/// at any step (peak |tau| over every step), none changing faster than 1000 N m/s, so the
/// clamping plant never clamps; no joint past a limit; tracked within `pos` m and `ori` degrees;
/// `proposed-descent` at or below 0.9 x `mke-damped`.
fn check_real(name: &str, s: &Scenario, pos: f64, ori: f64) {
    let results = run_all(s);
    let effort: Vec<f64> = s.model.joints.iter().map(|j| j.limits.effort).collect();
    for (m, r) in &results {
        assert!(r.mean_sum_abs_tau.is_finite() && r.steps == 13_000, "{name} {m}: {r:?}");
        assert!(r.joint_limit_violations.is_empty(), "{name} {m}: {:?}", r.joint_limit_violations);
        for (j, (peak, e)) in r.peak_abs_tau.iter().zip(&effort).enumerate() {
            assert!(peak <= e, "{name} {m}: joint {j} commanded {peak} N m, limit {e}");
        }
        assert!(r.torque_limit_violations.is_empty() && r.plant_saturation.is_empty(), "{name} {m}: {:?}", r.torque_limit_violations);
        assert!(r.max_torque_rate <= TORQUE_RATE_LIMIT && r.torque_rate_steps_over_limit == 0, "{name} {m}: {} N m/s", r.max_torque_rate);
        assert!(r.max_position_error_m < pos, "{name} {m}: {} m", r.max_position_error_m);
        assert!(r.max_orientation_error_rad < f64::to_radians(ori), "{name} {m}: {} rad", r.max_orientation_error_rad);
        assert!(r.task_degraded_s == 0.0, "{name} {m}: the task gave way for {} s", r.task_degraded_s);
    }
    assert!(ratio(&results, Method::ProposedDescent) <= 0.9, "{name}: {}", ratio(&results, Method::ProposedDescent));
}

/// The heavy lift at the Sawyer's rated 4 kg on a plant with the actuators the controller is told
/// (armature, damping, friction with stiction, torques clamped at the force ranges), with the
/// scenario's torque bounds (met through the null space, then clamped), rate limit and
/// disturbance observer on: every method within 2 mm and 1 degree (docs/method.md, "Actuators").
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn heavy_lift_real_on_matched_actuators() {
    let s = scenario("heavy-lift-real");
    assert_eq!(s.model.joints[4].armature, 1.0);
    assert!(s.plant_actuation.clamp_effort && s.plant_actuation.friction);
    assert!(s.safety.saturate_effort && s.safety.null_space_saturation && s.safety.torque_rate_limit == Some(1000.0));
    assert!(s.observer.gain > 0.0);
    check_real("matched", &s, 2e-3, 1.0);
}

/// heavy-lift-real on plants that differ from what the controller is told, in combination:
/// within 5 mm and 2 degrees, within the limits at every step.
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn heavy_lift_real_on_plants_the_controller_does_not_know() {
    for (name, plant) in [
        ("armature 0.8x, friction 2x, damping 3x", "armature_scale = 0.8\nfriction_scale = 2.0\ndamping_scale = 3.0"),
        ("armature 1.25x, friction 0.5x", "armature_scale = 1.25\nfriction_scale = 0.5"),
        ("payload 10 % heavier", "wrench_scale = 1.1"),
    ] {
        let path = format!("{}/../robots/scenarios/heavy-lift-real.toml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap().replace("[plant]\n", &format!("[plant]\n{plant}\n"));
        let s = Scenario::from_str(&text, std::path::Path::new(&path)).unwrap();
        check_real(name, &s, 5e-3, 2.0);
    }
}

/// The paper's 60 N on the same Sawyer: right_j4 needs about 10.35 sin(q5) N m of its 9 with the
/// tool down, so from our start (q5 = 0.39) the wrist must pass the band 1.05 < q5 < 2.09 with
/// right_j4 held on its limit. Every method finishes with every command within the force ranges
/// and 1000 N m/s, reporting the saturation in `status`. The torque-minimising methods use the
/// null space to carry the wrist across while the task is kept (far inside TSID's 21.5 mm /
/// 3.1 degrees), with no joint past a limit, and track within 2 mm and 1 degree over the last
/// 1.5 s, recorded at every control step. The MKE baselines have no torque objective to steer
/// the self-motion a held joint forces, so their bounds are met by the clamp alone: the task
/// gives way, reported as `task_degraded` with its shortfall, by what a clamped computed-torque
/// controller loses (docs/method.md, "Torque bounds through the redundancy").
#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn heavy_lift_overload_degrades_within_the_limits() {
    let path = format!("{}/../robots/scenarios/heavy-lift-overload.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap().replace("record_rate = 100.0", "record_rate = 1000.0");
    let s = Scenario::from_str(&text, std::path::Path::new(&path)).unwrap();
    assert_eq!(s.params.wrench.force.z, 60.0);
    let effort: Vec<f64> = s.model.joints.iter().map(|j| j.limits.effort).collect();
    for m in Method::ALL {
        let mut tail = (0.0f64, 0.0f64);
        let mut degraded_steps = 0usize;
        let r = simulate_with(
            &s,
            m,
            |_| {},
            |rec| {
                if rec.time >= s.duration - 1.5 {
                    tail = (tail.0.max(rec.outputs.position_error), tail.1.max(rec.outputs.orientation_error));
                }
                degraded_steps += usize::from(rec.outputs.status == brace_control::runtime::Status::TaskDegraded);
                Ok::<(), String>(())
            },
        )
        .unwrap()
        .summary;
        assert!(r.mean_sum_abs_tau.is_finite() && r.steps == 13_000, "{m}: {r:?}");
        for (j, (peak, e)) in r.peak_abs_tau.iter().zip(&effort).enumerate() {
            assert!(peak <= e, "{m}: joint {j} commanded {peak} N m, limit {e}");
        }
        assert!(r.torque_limit_violations.is_empty() && r.plant_saturation.is_empty(), "{m}: {:?}", r.torque_limit_violations);
        assert!(r.max_torque_rate <= TORQUE_RATE_LIMIT && r.torque_rate_steps_over_limit == 0, "{m}: {} N m/s", r.max_torque_rate);
        // The wrist is over its limit for seconds: the safety layer says so.
        assert!(r.safety_active_s > 1.0, "{m}: {} s", r.safety_active_s);
        assert!((degraded_steps as f64 * 1e-3 - r.task_degraded_s).abs() < 2e-3, "{m}: {degraded_steps} vs {} s", r.task_degraded_s);
        if matches!(m, Method::Proposed | Method::ProposedDescent) {
            assert!(r.joint_limit_violations.is_empty(), "{m}: {:?}", r.joint_limit_violations);
            assert!(
                r.max_position_error_m < 2e-3 && r.max_orientation_error_rad < 1f64.to_radians(),
                "{m}: {} m, {} rad",
                r.max_position_error_m,
                r.max_orientation_error_rad
            );
            assert!(tail.0 < 2e-3 && tail.1 < 1f64.to_radians(), "{m}: last 1.5 s {tail:?}");
        } else {
            // Clamped, as a computed-torque controller would be: the task gives way (reported)
            // by tens of millimetres, not more.
            assert!(
                r.task_degraded_s > 0.5 && r.max_position_shortfall > 0.1,
                "{m}: {} s, {} m/s^2",
                r.task_degraded_s,
                r.max_position_shortfall
            );
            assert!(
                r.max_position_error_m < 0.04 && r.max_orientation_error_rad < 15f64.to_radians(),
                "{m}: {} m, {} rad",
                r.max_position_error_m,
                r.max_orientation_error_rad
            );
        }
    }
}
