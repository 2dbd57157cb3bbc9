//! Exploration: the heavy-lift variants of the case-study test under one set of edits to
//! heavy-lift.toml; prints each variant's ratios and torque rates and whether the targets hold.
//!
//! cargo run --release -p brace-control --example sweep_heavy -- ["old=>new" ...]
//!
//! Each line: the best proposed method's ratio to mke-damped (`p` proposed, `pd` proposed-descent,
//! with their largest torque rates in N m/s), mke-damped's rate and the proposed methods' bound
//! max(200, 4 x mke-damped); `JL` marks a joint-limit violation, `TRK` tracking beyond 1 mm or
//! 0.5 degree. The last line says whether every target of the case-study test holds.
use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_control::simulation::simulate;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = format!("{}/../robots/scenarios/heavy-lift.toml", env!("CARGO_MANIFEST_DIR"));
    let mut base = std::fs::read_to_string(&path).unwrap();
    for a in &args {
        let (old, new) = a.split_once("=>").expect("an edit is 'old=>new'");
        assert!(base.contains(old), "no '{old}' in heavy-lift.toml");
        base = base.replace(old, &new.replace("\\n", "\n"));
    }
    let f60 = "force = [0.0, 0.0, 60.0]";
    let mut cases: Vec<(String, Vec<(String, String)>)> = vec![("shipped".into(), vec![])];
    for f in [40, 50, 70, 80] {
        cases.push((format!("{f} N"), vec![(f60.into(), format!("force = [0.0, 0.0, {f}.0]"))]));
    }
    for lift in ["0.50", "0.60"] {
        cases.push((
            format!("{lift} m lift"),
            vec![
                ("offset = [0.0, 0.0, 0.65]".into(), format!("offset = [0.0, 0.0, {lift}]")),
                ("offset = [0.0, 0.70, 0.65]".into(), format!("offset = [0.0, 0.70, {lift}]")),
            ],
        ));
    }
    cases.push((
        "0.60 m side".into(),
        vec![
            ("offset = [0.0, 0.70, 0.65]".into(), "offset = [0.0, 0.60, 0.65]".into()),
            ("offset = [0.0, 0.70, 0.0]".into(), "offset = [0.0, 0.60, 0.0]".into()),
        ],
    ));
    let mut worst: f64 = 0.0;
    let mut ok = true;
    for (name, edits) in &cases {
        let mut text = base.clone();
        for (o, n) in edits {
            assert!(text.contains(o.as_str()));
            text = text.replace(o.as_str(), n);
        }
        let s = Scenario::from_str(&text, std::path::Path::new(&path)).unwrap();
        let mut line = format!("{name:12}");
        let mut r = Vec::new();
        for m in [Method::MkeDamped, Method::Proposed, Method::ProposedDescent] {
            match simulate(&s, m, |_| {}) {
                Ok(x) => r.push(Some(x.summary)),
                Err(e) => {
                    line += &format!(" {m} ERR {e}");
                    r.push(None)
                }
            }
        }
        let Some(b) = &r[0] else {
            println!("{line}");
            ok = false;
            continue;
        };
        let bound = 200f64.max(4.0 * b.max_torque_rate);
        let mut best = f64::INFINITY;
        for (k, m) in [(1, "p"), (2, "pd")] {
            if let Some(x) = &r[k] {
                let ratio = x.mean_sum_abs_tau / b.mean_sum_abs_tau;
                best = best.min(ratio);
                let jl = !x.joint_limit_violations.is_empty();
                let trk = x.max_position_error_m >= 1e-3 || x.max_orientation_error_rad >= 0.5f64.to_radians();
                if x.max_torque_rate > bound || jl || trk {
                    ok = false;
                }
                line +=
                    &format!(" {m} {ratio:.4} {:6.1}{}{}", x.max_torque_rate, if jl { " JL" } else { "" }, if trk { " TRK" } else { "" });
            } else {
                ok = false;
            }
        }
        line += &format!(" | md {:5.1} bound {:5.1} best {best:.4}", b.max_torque_rate, bound);
        worst = worst.max(best);
        if best > 0.9 {
            ok = false;
        }
        println!("{line}");
    }
    println!("WORST {worst:.4} {}", if ok { "OK" } else { "FAIL" });
}
