//! `brace simulate` and `brace compare`: run case studies on the built-in plant.

use crate::plots;
use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate, SimulationResult, Summary};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Arguments of `brace simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Scenario file (TOML), e.g. robots/scenarios/blasting-b.toml.
    scenario: PathBuf,
    /// Controller: mke, mke-damped, proposed or proposed-descent.
    #[arg(long)]
    method: Method,
    /// Output directory (created).
    #[arg(long)]
    out: PathBuf,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

/// Arguments of `brace compare`.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output directory (created).
    #[arg(long)]
    out: PathBuf,
    /// Comma-separated methods (default: all).
    #[arg(long, value_delimiter = ',')]
    methods: Option<Vec<Method>>,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

fn bar(multi: &MultiProgress, label: &str) -> ProgressBar {
    let bar = multi.add(ProgressBar::new(1000));
    bar.set_style(
        ProgressStyle::with_template("{prefix:>18} [{bar:40}] {percent:>3}% {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

/// Progress bars that appear only on a terminal and only once a run has taken a second.
struct Progress {
    multi: MultiProgress,
    started: Instant,
    terminal: bool,
    shown: AtomicBool,
}

impl Progress {
    fn new() -> Self {
        Self {
            multi: MultiProgress::with_draw_target(ProgressDrawTarget::hidden()),
            started: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
            shown: AtomicBool::new(false),
        }
    }

    fn update(&self, bar: &ProgressBar, fraction: f64) {
        bar.set_position((fraction * 1000.0) as u64);
        if self.terminal && self.started.elapsed() > Duration::from_secs(1) && !self.shown.swap(true, Ordering::Relaxed) {
            self.multi.set_draw_target(ProgressDrawTarget::stderr());
        }
    }
}

/// Runs each method; a method that fails is reported and the others still run.
fn run_methods(scenario: &Scenario, methods: &[Method]) -> Vec<Result<SimulationResult, String>> {
    let progress = Progress::new();
    let multi = &progress.multi;
    let progress = &progress;
    // Methods are independent: run them on all cores.
    let results: Vec<Result<SimulationResult, String>> = std::thread::scope(|scope| {
        let handles: Vec<_> = methods
            .iter()
            .map(|&method| {
                let bar = bar(multi, method.name());
                scope.spawn(move || {
                    let result = simulate(scenario, method, |f| progress.update(&bar, f));
                    bar.finish();
                    result.map_err(|e| e.to_string())
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("simulation thread panicked".into()))).collect()
    });
    results
}

fn create_dir(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create output directory: {e}", dir.display()))
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

/// `timeseries.csv`: one row per recorded instant.
fn write_timeseries(path: &Path, scenario: &Scenario, result: &SimulationResult) -> Result<(), String> {
    let names = scenario.model.joint_names();
    let mut header = vec!["t".to_string()];
    for prefix in ["q", "qd", "tau", "tau_R"] {
        header.extend(names.iter().map(|n| format!("{prefix}_{n}")));
    }
    header.extend(["h", "sum_abs_tau", "position_error_m", "orientation_error_rad", "null_space_velocity", "sigma_min_lower_bound"].map(String::from));
    let file = std::fs::File::create(path).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    let io = |e: std::io::Error| format!("{}: {e}", path.display());
    writeln!(w, "{}", header.join(",")).map_err(io)?;
    for r in &result.records {
        let mut row = vec![r.time];
        row.extend(&r.q);
        row.extend(&r.qd);
        row.extend(&r.tau);
        row.extend(&r.tau_external);
        row.extend([r.torque_cost, r.sum_abs_tau, r.position_error, r.orientation_error, r.null_space_velocity, r.min_singular_value]);
        let text: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        writeln!(w, "{}", text.join(",")).map_err(io)?;
    }
    w.flush().map_err(io)
}

fn print_table(scenario: &Scenario, summaries: &[&Summary]) {
    let baseline = summaries.iter().find(|s| s.method == "mke-damped").map(|s| s.mean_sum_abs_tau);
    println!("scenario {}: {}", scenario.name, scenario.description);
    println!(
        "{:<17} {:>10} {:>8} {:>10} {:>10} {:>9} {:>9} {:>9} {:>13} {:<24} {:<24} {:<24}",
        "method", "mean|tau|", "ratio", "start|tau|", "final|tau|", "pos mm", "ori deg", "|N qd|", "dtau/dt N m/s", "at (joint, s)", "joint-limit violations", "torque-limit violations"
    );
    for s in summaries {
        let ratio = baseline.map_or("-".to_string(), |b| format!("{:.3}", s.mean_sum_abs_tau / b));
        let list = |v: &[brace_control::simulation::NamedViolation]| {
            if v.is_empty() {
                "none".to_string()
            } else {
                v.iter().map(|x| format!("{} {:.3}", x.joint, x.amount)).collect::<Vec<_>>().join(", ")
            }
        };
        let rate_at = match (&s.max_torque_rate_joint, s.max_torque_rate_time) {
            (Some(joint), Some(time)) => format!("{joint} {time:.3}"),
            _ => "-".to_string(),
        };
        println!(
            "{:<17} {:>10.3} {:>8} {:>10.3} {:>10.3} {:>9.4} {:>9.4} {:>9.3} {:>13.1} {:<24} {:<24} {:<24}",
            s.method,
            s.mean_sum_abs_tau,
            ratio,
            s.initial_sum_abs_tau,
            s.final_sum_abs_tau,
            s.max_position_error_m * 1e3,
            s.max_orientation_error_rad.to_degrees(),
            s.max_null_space_velocity,
            s.max_torque_rate,
            rate_at,
            list(&s.joint_limit_violations),
            list(&s.torque_limit_violations)
        );
    }
}

/// Runs `brace simulate`.
pub fn run_simulate(args: &SimulateArgs) -> Result<(), String> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    create_dir(&args.out)?;
    let result = run_methods(&scenario, &[args.method]).remove(0)?;
    write_timeseries(&args.out.join("timeseries.csv"), &scenario, &result)?;
    let json = serde_json::to_string_pretty(&result.summary).map_err(|e| e.to_string())?;
    write(&args.out.join("summary.json"), &json)?;
    if !args.no_plots {
        plots::all(&args.out, &scenario, std::slice::from_ref(&result))?;
    }
    print_table(&scenario, &[&result.summary]);
    println!("wrote {}", args.out.display());
    Ok(())
}

/// Runs `brace compare`.
pub fn run_compare(args: &CompareArgs) -> Result<(), String> {
    let scenario = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    create_dir(&args.out)?;
    let mut methods = args.methods.clone().unwrap_or_else(|| Method::ALL.to_vec());
    let mut seen = std::collections::HashSet::new();
    methods.retain(|m| seen.insert(*m));
    let outcomes = run_methods(&scenario, &methods);
    let mut failures = Vec::new();
    let mut results = Vec::new();
    for outcome in outcomes {
        match outcome {
            Ok(r) => results.push(r),
            Err(e) => failures.push(e),
        }
    }
    let mut object = serde_json::Map::new();
    for r in &results {
        object.insert(r.summary.method.clone(), serde_json::to_value(&r.summary).map_err(|e| e.to_string())?);
        let dir = args.out.join(&r.summary.method);
        create_dir(&dir)?;
        write_timeseries(&dir.join("timeseries.csv"), &scenario, r)?;
        write(&dir.join("summary.json"), &serde_json::to_string_pretty(&r.summary).map_err(|e| e.to_string())?)?;
    }
    write(&args.out.join("comparison.json"), &serde_json::to_string_pretty(&serde_json::Value::Object(object)).map_err(|e| e.to_string())?)?;
    if !args.no_plots {
        plots::all(&args.out, &scenario, &results)?;
    }
    print_table(&scenario, &results.iter().map(|r| &r.summary).collect::<Vec<_>>());
    println!("wrote {}", args.out.display());
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("{} of {} methods failed (the others were written):\n  {}", failures.len(), methods.len(), failures.join("\n  ")))
    }
}
