//! Exploration: run a shipped scenario with text edits under some methods and print the summary
//! figures (ratio to mke-damped, torque rate, limits, tracking). Optionally dump every control step
//! (`--csv DIR`: one DIR/METHOD.csv per method, columns time, q, qd, tau, position error,
//! orientation error, |N qd|, smallest singular value, sum |tau|, h, tau_R).
//!
//! cargo run --release -p brace-control --example tune_variants -- heavy-lift "old=>new" ... [--methods a,b] [--csv DIR]
use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_control::simulation::simulate;
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = &args[0];
    let path = format!("{}/../robots/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(&path).unwrap();
    let mut methods: Vec<Method> = Method::ALL.to_vec();
    let mut csv: Option<String> = None;
    let mut i = 1;
    while i < args.len() {
        if args[i] == "--methods" {
            methods = args[i + 1].split(',').map(|m| m.parse().unwrap()).collect();
            i += 2;
        } else if args[i] == "--csv" {
            csv = Some(args[i + 1].clone());
            i += 2;
        } else {
            let (old, new) = args[i].split_once("=>").unwrap();
            let new = new.replace("\\n", "\n");
            assert!(text.contains(old), "no '{old}'");
            text = text.replace(old, &new);
            i += 1;
        }
    }
    if csv.is_some() {
        text = text.replace("record_rate = 100.0", "record_rate = 1000.0");
    }
    let s = Scenario::from_str(&text, std::path::Path::new(&path)).unwrap();
    if !methods.contains(&Method::MkeDamped) {
        methods.insert(0, Method::MkeDamped);
    }
    let mut base = f64::NAN;
    for m in methods {
        let r = simulate(&s, m, |_| {}).unwrap();
        let x = &r.summary;
        if m == Method::MkeDamped {
            base = x.mean_sum_abs_tau;
        }
        let jl: Vec<String> = x.joint_limit_violations.iter().map(|v| format!("{} {:.3}", v.joint, v.amount)).collect();
        let tl: Vec<String> = x.torque_limit_violations.iter().map(|v| format!("{} {:.1}", v.joint, v.amount)).collect();
        println!(
            "{m:17} mean {:7.3} ratio {:.4} rate {:8.1} {:?} t={:?} pos {:.3} mm ori {:.3} deg jl [{}] tl [{}]",
            x.mean_sum_abs_tau,
            x.mean_sum_abs_tau / base,
            x.max_torque_rate,
            x.max_torque_rate_joint,
            x.max_torque_rate_time,
            x.max_position_error_m * 1e3,
            x.max_orientation_error_rad.to_degrees(),
            jl.join(", "),
            tl.join(", ")
        );
        if let Some(dir) = &csv {
            std::fs::create_dir_all(dir).unwrap();
            let mut f = std::io::BufWriter::new(std::fs::File::create(format!("{dir}/{m}.csv")).unwrap());
            for rec in &r.records {
                let row: Vec<String> = std::iter::once(rec.time)
                    .chain(rec.q.iter().copied())
                    .chain(rec.qd.iter().copied())
                    .chain(rec.outputs.tau.iter().copied())
                    .chain([
                        rec.outputs.position_error,
                        rec.outputs.orientation_error,
                        rec.outputs.null_space_velocity,
                        rec.outputs.min_singular_value,
                        rec.outputs.sum_abs_tau,
                        rec.outputs.torque_cost,
                    ])
                    .chain(rec.outputs.tau_external.iter().copied())
                    .map(|v| format!("{v:.6e}"))
                    .collect();
                writeln!(f, "{}", row.join(",")).unwrap();
            }
        }
    }
}
