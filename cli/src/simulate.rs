//! `brace simulate` and `brace compare`: run case studies on the built-in plant.

use crate::output::{self, AtomicFile, Failure};
use crate::{outln, plots};
use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_control::simulation::{simulate_with, SimulationResult, Summary};
use brace_control::timeseries::{Columns, CsvWriter};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Arguments of `brace simulate`.
#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Scenario file (TOML), e.g. robots/scenarios/blasting-b.toml.
    scenario: PathBuf,
    /// Controller: mke, mke-damped, proposed or proposed-descent.
    #[arg(long, value_parser = parse_method)]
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
    /// Comma-separated methods (default: all); spaces around names are ignored.
    #[arg(long, value_delimiter = ',', value_parser = parse_method)]
    methods: Option<Vec<Method>>,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

/// A method name, spaces around it ignored (as `--q` ignores them around numbers).
fn parse_method(text: &str) -> Result<Method, String> {
    text.trim().parse()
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

/// Runs one method, streaming its rows into `csv` (written atomically; removed if the run fails).
fn run_one(scenario: &Scenario, method: Method, csv: &Path, progress: impl FnMut(f64)) -> Result<SimulationResult, String> {
    let file = AtomicFile::create(csv)?;
    let columns = Columns::new(scenario, method).map_err(|e| e.to_string())?;
    let mut writer = CsvWriter::new(file, columns).map_err(|e| format!("{}: cannot write: {e}", csv.display()))?;
    let result = simulate_with(scenario, method, progress, |record| {
        writer.write(record).map_err(|e| format!("{}: cannot write: {e}", csv.display()))
    })
    .map_err(|e| e.to_string())?;
    let file = writer.finish().map_err(|e| format!("{}: cannot write: {e}", csv.display()))?;
    file.commit()?;
    Ok(result)
}

/// Runs each method (in parallel), each writing `timeseries.csv` in its directory as it goes; a
/// method that fails is reported and the others still run.
fn run_methods(scenario: &Scenario, jobs: &[(Method, PathBuf)]) -> Vec<Result<SimulationResult, String>> {
    let progress = Progress::new();
    let multi = &progress.multi;
    let progress = &progress;
    std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .map(|(method, csv)| {
                let bar = bar(multi, method.name());
                scope.spawn(move || {
                    let result = run_one(scenario, *method, csv, |f| progress.update(&bar, f));
                    bar.finish();
                    result
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|_| Err("simulation thread panicked".into()))).collect()
    })
}

fn create_dir(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create output directory: {e}", dir.display()))
}

fn summary_json(summary: &Summary) -> Result<String, String> {
    serde_json::to_string_pretty(summary)
        .map(|mut s| {
            s.push('\n');
            s
        })
        .map_err(|e| e.to_string())
}

fn table(scenario: &Scenario, summaries: &[&Summary]) -> String {
    let mut out = String::new();
    let baseline = summaries.iter().find(|s| s.method == "mke-damped").map(|s| s.mean_sum_abs_tau).filter(|b| b.is_finite() && *b > 0.0);
    outln!(out, "scenario {}: {}", scenario.name, scenario.description);
    if let Some(end) = scenario.cut_short() {
        outln!(out, "note: the run stops at {} s, before the last waypoint ({end} s): the task is cut short", scenario.duration);
    }
    outln!(
        out,
        "{:<17} {:>10} {:>8} {:>10} {:>10} {:>9} {:>9} {:>9} {:>13} {:<24} {:<24} {:<24} {:<24}",
        "method",
        "mean|tau|",
        "ratio",
        "start|tau|",
        "final|tau|",
        "pos mm",
        "ori deg",
        "|N qd|",
        "dtau/dt N m/s",
        "at (joint, s)",
        "joint-limit violations",
        "torque-limit violations",
        "plant clamped (s)"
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
        let clamped = if s.plant_saturation.is_empty() {
            "none".to_string()
        } else {
            s.plant_saturation.iter().map(|x| format!("{} {:.3}", x.joint, x.seconds)).collect::<Vec<_>>().join(", ")
        };
        let rate_at = match (&s.max_torque_rate_joint, s.max_torque_rate_time) {
            (Some(joint), Some(time)) => format!("{joint} {time:.3}"),
            _ => "-".to_string(),
        };
        outln!(
            out,
            "{:<17} {:>10.3} {:>8} {:>10.3} {:>10.3} {:>9.4} {:>9.4} {:>9.3} {:>13.1} {:<24} {:<24} {:<24} {:<24}",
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
            list(&s.torque_limit_violations),
            clamped
        );
    }
    out
}

fn load(path: &Path) -> Result<Scenario, String> {
    let scenario = Scenario::load(path).map_err(|e| e.to_string())?;
    for w in &scenario.model.warnings {
        output::warn(w);
    }
    Ok(scenario)
}

/// Runs `brace simulate`.
pub fn run_simulate(args: &SimulateArgs) -> Result<(), Failure> {
    let scenario = load(&args.scenario)?;
    create_dir(&args.out)?;
    let result = run_methods(&scenario, &[(args.method, args.out.join("timeseries.csv"))]).remove(0)?;
    output::write_file(&args.out.join("summary.json"), summary_json(&result.summary)?.as_bytes())?;
    if !args.no_plots {
        plots::all(&args.out, &scenario, std::slice::from_ref(&result))?;
    }
    let mut text = table(&scenario, &[&result.summary]);
    outln!(text, "wrote {}", args.out.display());
    output::print(&text)
}

/// Files `brace compare` writes into a method's directory.
const METHOD_FILES: [&str; 2] = ["timeseries.csv", "summary.json"];

/// Removes our files from method directories of an earlier run that this run did not write (a
/// method not asked for, or one that failed), and the directory when that empties it.
fn remove_stale(out: &Path, written: &[&str]) -> Result<(), String> {
    for method in Method::ALL {
        let dir = out.join(method.name());
        if written.contains(&method.name()) || !dir.is_dir() {
            continue;
        }
        let mut removed = false;
        for name in METHOD_FILES {
            let file = dir.join(name);
            if file.is_file() {
                std::fs::remove_file(&file).map_err(|e| format!("{}: cannot remove stale result: {e}", file.display()))?;
                removed = true;
            }
        }
        let _ = std::fs::remove_dir(&dir);
        if removed {
            output::note(&format!("note: removed {} (results of an earlier run)", dir.display()));
        }
    }
    Ok(())
}

/// Runs `brace compare`.
pub fn run_compare(args: &CompareArgs) -> Result<(), Failure> {
    let scenario = load(&args.scenario)?;
    create_dir(&args.out)?;
    let mut methods = args.methods.clone().unwrap_or_else(|| Method::ALL.to_vec());
    let mut seen = std::collections::HashSet::new();
    methods.retain(|m| seen.insert(*m));
    let mut jobs = Vec::new();
    for &m in &methods {
        let dir = args.out.join(m.name());
        create_dir(&dir)?;
        jobs.push((m, dir.join("timeseries.csv")));
    }
    let outcomes = run_methods(&scenario, &jobs);
    let mut failures = Vec::new();
    let mut results = Vec::new();
    for outcome in outcomes {
        match outcome {
            Ok(r) => results.push(r),
            Err(e) => failures.push(e),
        }
    }
    if results.is_empty() {
        // Nothing is written: an earlier run's files in --out stay as they were, consistent.
        for (m, _) in &jobs {
            let _ = std::fs::remove_dir(args.out.join(m.name()));
        }
        return Err(format!("all {} methods failed; nothing written:\n  {}", methods.len(), failures.join("\n  ")).into());
    }
    let mut object = serde_json::Map::new();
    for r in &results {
        object.insert(r.summary.method.clone(), serde_json::to_value(&r.summary).map_err(|e| e.to_string())?);
        let dir = args.out.join(&r.summary.method);
        output::write_file(&dir.join("summary.json"), summary_json(&r.summary)?.as_bytes())?;
    }
    let written: Vec<&str> = results.iter().map(|r| r.summary.method.as_str()).collect();
    remove_stale(&args.out, &written)?;
    let comparison = serde_json::to_string_pretty(&serde_json::Value::Object(object)).map_err(|e| e.to_string())? + "\n";
    output::write_file(&args.out.join("comparison.json"), comparison.as_bytes())?;
    if !args.no_plots {
        plots::all(&args.out, &scenario, &results)?;
    }
    let mut text = table(&scenario, &results.iter().map(|r| &r.summary).collect::<Vec<_>>());
    outln!(text, "wrote {}", args.out.display());
    output::print(&text)?;
    if failures.is_empty() {
        Ok(())
    } else {
        Err(format!("{} of {} methods failed (the others were written):\n  {}", failures.len(), methods.len(), failures.join("\n  "))
            .into())
    }
}
