//! The paper's two case studies on our scenario files, run end to end on the built-in plant, with
//! the results docs/method.md reports. Release builds only (scripts/test.sh runs them so): a
//! debug build takes minutes.

use brace_control::controllers::Method;
use brace_control::ik::inverse_kinematics;
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate, Summary};
use brace_control::{forward_kinematics, frame_pose, Data};
use std::collections::HashMap;

fn scenario(name: &str) -> Scenario {
    Scenario::load(format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn run_all(s: &Scenario) -> HashMap<Method, Summary> {
    Method::ALL
        .into_iter()
        .map(|m| (m, simulate(s, m, |_| {}).unwrap_or_else(|e| panic!("{}: {e}", s.name)).summary))
        .collect()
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

fn excess(s: &Summary, joint: &str) -> f64 {
    s.torque_limit_violations.iter().find(|v| v.joint == joint).map_or(0.0, |v| v.amount)
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn blasting_from_a_poor_start() {
    let s = scenario("blasting-b");
    let r = run_all(&s);
    check_every_run("blasting-b", &r);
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
    assert!(r[&Method::Proposed].joint_limit_violations.is_empty());
    assert!(ratio(&r, Method::Proposed) <= 1.0, "proposed / mke-damped = {}", ratio(&r, Method::Proposed));
}

#[test]
#[cfg_attr(debug_assertions, ignore = "slow in debug builds; scripts/test.sh runs it with --release")]
fn heavy_lift() {
    let s = scenario("heavy-lift");
    let r = run_all(&s);
    check_every_run("heavy-lift", &r);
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
        let seed: Vec<f64> = model.joints.iter().map(|j| {
            let (lo, hi) = (j.limits.lower.max(-3.0), j.limits.upper.min(3.0));
            lo + (hi - lo) * next()
        }).collect();
        let Ok(q0) = inverse_kinematics(model, model.tip, &pose.translation, &pose.rotation, &seed) else { continue };
        // Start strictly inside the limits (IK clamps onto them).
        if model.joints.iter().zip(&q0).any(|(j, q)| (q - j.limits.lower).min(j.limits.upper - q) < 0.02 * (j.limits.upper - j.limits.lower).min(2.0)) {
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
