//! `brace-service`: the Brace controller as a Zenoh service (docs/protocol.md).

use brace_control::controllers::Method;
use brace_service::service::ControllerService;
use brace_service::settings::{ControllerSettings, ServiceSettings, Watchdog};
use brace_service::zconf;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use zenoh::Wait;

mod bench;

/// The Brace controller as a Zenoh service: joint states in, one torque command per state out.
#[derive(Parser, Debug)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Latency benchmark: a paced plant-like client against a service and a bare Zenoh echo.
    Bench(bench::BenchArgs),
    /// A bare Zenoh echo (the benchmark's floor): republishes `<prefix>/ping` on `<prefix>/pong`.
    #[command(hide = true)]
    Echo(bench::EchoArgs),
}

#[derive(Args, Debug)]
struct ServeArgs {
    /// Scenario file (TOML) of the one controller, e.g. robots/scenarios/heavy-lift.toml.
    #[arg(long, conflicts_with = "config", required_unless_present = "config")]
    scenario: Option<PathBuf>,
    /// Controller: mke, mke-damped, proposed or proposed-descent.
    #[arg(long, conflicts_with = "config", required_unless_present = "config")]
    method: Option<Method>,
    /// Robot id; the keys are under brace/<robot-id>.
    #[arg(long, conflicts_with = "config", required_unless_present = "config")]
    robot_id: Option<String>,
    /// Key prefix instead of brace/<robot-id>.
    #[arg(long, conflicts_with = "config")]
    key_prefix: Option<String>,
    /// Watchdog timeout (ms): no state for this long and the status goes to stale.
    #[arg(long, conflicts_with = "config", default_value_t = 100)]
    watchdog_ms: u64,
    /// Clamp every torque to its URDF effort limit (reported in each command).
    #[arg(long, conflicts_with = "config")]
    saturate_effort: bool,
    /// Limit each torque's rate of change (N m/s per joint; 1000 is libfranka's cap).
    #[arg(long, conflicts_with = "config")]
    torque_rate_limit: Option<f64>,
    /// Service config file (TOML) with several controllers.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Listen endpoint(s), replacing the config's (default tcp/127.0.0.1:7447).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh config (json5), applied key by key on top of the embedded loopback-only default.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Also serve a bare echo on this session, `bench/echo-in/ping` back on `bench/echo-in/pong`
    /// with pongs of this many bytes: `brace-service bench`'s same-process floor.
    #[arg(long, hide = true)]
    bench_echo_bytes: Option<usize>,
}

fn settings(args: &ServeArgs) -> Result<ServiceSettings, String> {
    let mut settings = match &args.config {
        Some(file) => ServiceSettings::load(file)?,
        None => {
            let (Some(scenario), Some(method), Some(robot)) = (&args.scenario, args.method, &args.robot_id) else {
                return Err("give --scenario, --method and --robot-id, or --config FILE".into());
            };
            let mut c = ControllerSettings::new(robot, scenario.clone(), method);
            if let Some(p) = &args.key_prefix {
                c.key_prefix = p.clone();
            }
            c.watchdog = Watchdog { timeout_ms: args.watchdog_ms, ..Watchdog::default() };
            c.saturate_effort = args.saturate_effort;
            c.torque_rate_limit = args.torque_rate_limit;
            ServiceSettings { controllers: vec![c], zenoh_config: None, listen: Vec::new() }
        }
    };
    if args.zenoh_config.is_some() {
        settings.zenoh_config = args.zenoh_config.clone();
    }
    if !args.listen.is_empty() {
        settings.listen = args.listen.clone();
    }
    settings.check()?;
    Ok(settings)
}

/// Waits for SIGINT or SIGTERM.
fn wait_for_signal() -> Result<(), String> {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| format!("signal runtime: {e}"))?;
    rt.block_on(async {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate()).map_err(|e| format!("SIGTERM handler: {e}"))?;
        let mut int = signal(SignalKind::interrupt()).map_err(|e| format!("SIGINT handler: {e}"))?;
        tokio::select! {
            _ = term.recv() => tracing::info!("SIGTERM"),
            _ = int.recv() => tracing::info!("SIGINT"),
        }
        Ok(())
    })
}

fn serve(args: &ServeArgs) -> Result<(), String> {
    let settings = settings(args)?;
    let config = zconf::service(settings.zenoh_config.as_deref(), &settings.listen).map_err(|e| e.to_string())?;
    let endpoints = zconf::listen_endpoints(&config);
    let session = zenoh::open(config).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))?;
    let echo = args.bench_echo_bytes.map(|bytes| bench::declare_echo(&session, "bench/echo-in", bytes)).transpose()?;
    let mut services = Vec::new();
    for c in &settings.controllers {
        services.push(ControllerService::start(&session, c.clone())?);
    }
    let list = |f: &dyn Fn(&ControllerService) -> String| services.iter().map(f).collect::<Vec<_>>().join(",");
    println!(
        "serving robots={} prefixes={} methods={} endpoints={}",
        list(&|s| s.settings.robot_id.clone()),
        list(&|s| s.keys.prefix.clone()),
        list(&|s| s.settings.method.name().to_string()),
        endpoints.join(",")
    );
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let waited = wait_for_signal();
    for s in services {
        s.stop();
    }
    drop(echo);
    if let Err(e) = session.close().wait() {
        tracing::warn!("closing the session: {e}");
    }
    println!("stopped");
    waited
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "warn,zenoh::net::routing::hat=error,brace_service=info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Bench(args)) => bench::run(args),
        Some(Command::Echo(args)) => bench::echo(args),
        None => serve(&cli.serve),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
