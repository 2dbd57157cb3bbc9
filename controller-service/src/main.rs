//! `brace-service`: the Brace controller as a Zenoh service (docs/protocol.md).
//!
//! Exit codes as `brace`'s: 0 on success and after SIGINT or SIGTERM; 2 on a usage error (clap's
//! message: an unknown or missing option, or a value that is not valid for its option); 1 on any
//! other error (`error: ...` on stderr, naming the file or field, then each cause), for example a
//! scenario or config file that cannot be read or used, or an endpoint already in use.

use brace_control::controllers::Method;
use brace_service::keys::check_prefix;
use brace_service::ros2::{self, Ros2Settings};
use brace_service::service::{ControllerService, StartError};
use brace_service::settings::{check_robot_id, ControllerSettings, Protocol, ServiceSettings, SettingsError, Watchdog};
use brace_service::zconf;
use clap::{CommandFactory, Parser};
use std::path::PathBuf;
use std::process::ExitCode;
use zenoh::Wait;

/// The Brace controller as a Zenoh service: joint states in, one torque command per state out.
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    /// Scenario file (TOML) of the one controller, e.g. robots/scenarios/heavy-lift.toml.
    #[arg(long, conflicts_with = "config", required_unless_present = "config")]
    scenario: Option<PathBuf>,
    /// Controller: mke, mke-damped, proposed or proposed-descent.
    #[arg(long, conflicts_with = "config", required_unless_present = "config")]
    method: Option<Method>,
    /// Robot id; the keys are under brace/<robot-id>.
    #[arg(long, conflicts_with = "config", required_unless_present = "config", value_parser = robot_id)]
    robot_id: Option<String>,
    /// Key prefix instead of brace/<robot-id>.
    #[arg(long, conflicts_with = "config", value_parser = key_prefix)]
    key_prefix: Option<String>,
    /// Watchdog timeout (ms): no state for this long and the status goes to stale.
    #[arg(long, conflicts_with = "config", default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=60_000))]
    watchdog_ms: u64,
    /// Clamp every torque to its URDF effort limit (reported in each command).
    #[arg(long, conflicts_with = "config")]
    saturate_effort: bool,
    /// Limit each torque's rate of change (N m/s per joint; 1000 is libfranka's cap).
    #[arg(long, conflicts_with = "config", value_parser = torque_rate)]
    torque_rate_limit: Option<f64>,
    /// native: brace/<robot>/state in, .../command out; ros2: a ROS 2 node on rmw_zenoh
    /// (sensor_msgs/JointState in, std_msgs/Float64MultiArray out; docs/ros2.md).
    #[arg(long, conflicts_with = "config", value_enum, default_value_t = Protocol::Native)]
    protocol: Protocol,
    /// ROS 2 domain id, the first chunk of every ROS key (default: ROS_DOMAIN_ID, else 0).
    #[arg(long, conflicts_with = "config", value_parser = clap::value_parser!(u32).range(0..=ros2::names::MAX_DOMAIN_ID as i64))]
    ros_domain_id: Option<u32>,
    /// ROS 2 node name [default: brace_controller].
    #[arg(long, conflicts_with = "config")]
    node_name: Option<String>,
    /// ROS 2 namespace, e.g. /robot1 [default: none].
    #[arg(long, conflicts_with = "config")]
    ros_namespace: Option<String>,
    /// Topic of sensor_msgs/msg/JointState in; relative names are under the namespace
    /// [default: /joint_states].
    #[arg(long, conflicts_with = "config")]
    joint_states_topic: Option<String>,
    /// Topic of std_msgs/msg/Float64MultiArray out: the torques in chain order
    /// [default: /effort_controller/commands].
    #[arg(long, conflicts_with = "config")]
    commands_topic: Option<String>,
    /// Service config file (TOML) with several controllers.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Listen endpoint(s), replacing the config's (default tcp/127.0.0.1:7447; with --protocol
    /// ros2 none: the service connects to the router at tcp/127.0.0.1:7447).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh config (json5), applied key by key on top of the embedded loopback-only default.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
}

fn robot_id(text: &str) -> Result<String, String> {
    check_robot_id(text).map(|()| text.to_string())
}

fn key_prefix(text: &str) -> Result<String, String> {
    check_prefix(text).map(|()| text.to_string())
}

fn torque_rate(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(r) if r.is_finite() && r > 0.0 => Ok(r),
        _ => Err(format!("{text:?}: expected a positive number (N m/s)")),
    }
}

/// Why the service could not run (exit code 1). Each keeps its cause, printed after it.
#[derive(Debug, thiserror::Error)]
enum Error {
    /// The service config file (`--config`).
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The settings as a whole (a `--config` file's are checked when it is read).
    #[error("{0}")]
    Check(String),
    /// The Zenoh config (the file or `--listen`).
    #[error(transparent)]
    ZenohConfig(#[from] zconf::ConfigError),
    /// Zenoh refused the session (for example an endpoint in use).
    #[error("cannot open the Zenoh session")]
    Session(#[source] zenoh::Error),
    /// A controller (its scenario, its runtime, its Zenoh declarations).
    #[error(transparent)]
    Start(#[from] StartError),
    /// The signal handlers could not be installed.
    #[error("cannot wait for SIGINT and SIGTERM")]
    Signal(#[source] std::io::Error),
}

fn settings(cli: &Cli) -> Result<ServiceSettings, Error> {
    let mut settings = match &cli.config {
        Some(file) => ServiceSettings::load(file)?,
        None => {
            let (Some(scenario), Some(method), Some(robot)) = (&cli.scenario, cli.method, &cli.robot_id) else {
                // clap requires the three without --config; a usage error all the same.
                Cli::command()
                    .error(clap::error::ErrorKind::MissingRequiredArgument, "give --scenario, --method and --robot-id, or --config FILE")
                    .exit()
            };
            let mut c = ControllerSettings::new(robot, scenario.clone(), method);
            if let Some(p) = &cli.key_prefix {
                c.key_prefix = p.clone();
            }
            c.watchdog = Watchdog { timeout_ms: cli.watchdog_ms, ..Watchdog::default() };
            c.saturate_effort = cli.saturate_effort;
            c.torque_rate_limit = cli.torque_rate_limit;
            if cli.protocol == Protocol::Ros2 {
                let domain_id = match cli.ros_domain_id {
                    Some(d) => d,
                    None => ros2::domain_from_env().map_err(Error::Check)?,
                };
                let d = Ros2Settings::default();
                c.ros2 = Some(Ros2Settings {
                    domain_id,
                    node_name: cli.node_name.clone().unwrap_or(d.node_name),
                    namespace: cli.ros_namespace.clone().unwrap_or(d.namespace),
                    joint_states_topic: cli.joint_states_topic.clone().unwrap_or(d.joint_states_topic),
                    commands_topic: cli.commands_topic.clone().unwrap_or(d.commands_topic),
                });
            } else if let Some(option) = ros_options_given(cli) {
                Cli::command().error(clap::error::ErrorKind::ArgumentConflict, format!("{option} needs --protocol ros2")).exit()
            }
            ServiceSettings { controllers: vec![c], zenoh_config: None, listen: Vec::new() }
        }
    };
    if cli.zenoh_config.is_some() {
        settings.zenoh_config = cli.zenoh_config.clone();
    }
    if !cli.listen.is_empty() {
        settings.listen = cli.listen.clone();
    }
    settings.check().map_err(Error::Check)?;
    Ok(settings)
}

/// A ROS 2 option given without `--protocol ros2` (a usage error, not silently ignored).
fn ros_options_given(cli: &Cli) -> Option<&'static str> {
    [
        (cli.ros_domain_id.is_some(), "--ros-domain-id"),
        (cli.node_name.is_some(), "--node-name"),
        (cli.ros_namespace.is_some(), "--ros-namespace"),
        (cli.joint_states_topic.is_some(), "--joint-states-topic"),
        (cli.commands_topic.is_some(), "--commands-topic"),
    ]
    .into_iter()
    .find_map(|(given, name)| given.then_some(name))
}

/// SIGINT and SIGTERM handlers, installed before anything is served: a signal that comes as soon
/// as the `serving` line is out (or before) is held until [`Signals::wait`], and the service
/// stops in order instead of being killed by the default action.
struct Signals {
    runtime: tokio::runtime::Runtime,
    term: tokio::signal::unix::Signal,
    int: tokio::signal::unix::Signal,
}

impl Signals {
    fn install() -> Result<Signals, Error> {
        use tokio::signal::unix::{signal, SignalKind};
        let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(Error::Signal)?;
        let (term, int) = {
            let _inside = runtime.enter();
            (signal(SignalKind::terminate()).map_err(Error::Signal)?, signal(SignalKind::interrupt()).map_err(Error::Signal)?)
        };
        Ok(Signals { runtime, term, int })
    }

    /// Waits for SIGINT or SIGTERM (also one that came since [`Signals::install`]).
    fn wait(self) {
        let Signals { runtime, mut term, mut int } = self;
        runtime.block_on(async move {
            tokio::select! {
                _ = term.recv() => tracing::info!("SIGTERM"),
                _ = int.recv() => tracing::info!("SIGINT"),
            }
        });
    }
}

fn serve(cli: &Cli) -> Result<(), Error> {
    let signals = Signals::install()?;
    let settings = settings(cli)?;
    let config = zconf::service(settings.zenoh_config.as_deref(), &settings.listen, settings.any_ros2())?;
    let endpoints = zconf::listen_endpoints(&config);
    let connect = zconf::connect_endpoints(&config);
    let session = zenoh::open(config).wait().map_err(Error::Session)?;
    let mut services = Vec::new();
    for c in &settings.controllers {
        services.push(ControllerService::start(&session, c.clone())?);
    }
    let list = |f: &dyn Fn(&ControllerService) -> String| services.iter().map(f).collect::<Vec<_>>().join(",");
    println!(
        "serving robots={} prefixes={} methods={} endpoints={} session={} protocols={} connect={}",
        list(&|s| s.settings.robot_id.clone()),
        list(&|s| s.keys.prefix.clone()),
        list(&|s| s.settings.method.name().to_string()),
        endpoints.join(","),
        session.zid(),
        list(&|s| format!("{:?}", s.settings.protocol()).to_lowercase()),
        connect.join(",")
    );
    use std::io::Write;
    let _ = std::io::stdout().flush();
    signals.wait();
    for s in services {
        s.stop();
    }
    if let Err(e) = session.close().wait() {
        tracing::warn!("closing the session: {e}");
    }
    println!("stopped");
    Ok(())
}

/// `error`, then each of its causes not already in the text: `X: Y: Z`.
fn chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(e) = cause {
        let more = e.to_string();
        if !text.contains(&more) {
            text.push_str(": ");
            text.push_str(&more);
        }
        cause = e.source();
    }
    text
}

fn main() -> ExitCode {
    brace_service::init_logging();
    // Usage errors: clap's message and exit code 2; --help and --version: stdout, exit code 0.
    let cli = Cli::parse();
    match serve(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", chain(&e));
            ExitCode::FAILURE
        }
    }
}
