use brace_control::ik::inverse_kinematics;
use brace_control::scenario::Scenario;
use brace_control::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = Scenario::load(&args[1]).unwrap();
    let m = &sc.model;
    let mut d = Data::new(m);
    forward_kinematics(m, &mut d, &sc.q0).unwrap();
    let pose = frame_pose(m, &d, m.tip);
    let mut state = 12345u64;
    let mut rnd = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut found = vec![];
    for _ in 0..400 {
        let seed: Vec<f64> = m
            .joints
            .iter()
            .map(|j| {
                let lo = j.limits.lower.max(-3.0);
                let hi = j.limits.upper.min(3.0);
                lo + (hi - lo) * rnd()
            })
            .collect();
        if let Ok(q) = inverse_kinematics(m, m.tip, &pose.translation, &pose.rotation, &seed) {
            let tr = external_torque(m, &mut d, &q, &sc.params.wrench).unwrap().clone();
            let g = gravity_torque(m, &mut d, &q).unwrap().clone();
            let s: f64 = (tr + g).iter().map(|x| x.abs()).sum();
            // margin to limits (fraction of range)
            let margin = m
                .joints
                .iter()
                .zip(&q)
                .map(|(j, &x)| (x - j.limits.lower).min(j.limits.upper - x) / (j.limits.upper - j.limits.lower))
                .fold(1.0, f64::min);
            found.push((s, margin, q));
        }
    }
    found.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    for (s, margin, q) in found.iter().step_by((found.len() / 25).max(1)) {
        println!("{s:8.3} margin {margin:.3} q = [{}]", q.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "));
    }
    println!("{} solutions", found.len());
}
