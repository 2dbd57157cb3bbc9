//! The benchmark's child processes besides the shipped service: a bare Zenoh echo in its own
//! process (`echo`), and the service with a second echo on its own session (`serve`; with
//! `--ros2-robot-id`, a ROS 2 controller beside the native one on that same session, for the
//! comparison of the two paths).

use brace_control::controllers::Method;
use brace_service::codec::MAX_PAYLOAD;
use brace_service::ros2::Ros2Settings;
use brace_service::service::ControllerService;
use brace_service::settings::{ControllerSettings, ServiceSettings, Watchdog};
use brace_service::zconf;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use zenoh::bytes::ZBytes;
use zenoh::{Session, Wait};

/// Arguments of `echo`.
#[derive(Args, Debug)]
pub struct EchoArgs {
    /// Listen endpoint(s).
    #[arg(long)]
    listen: Vec<String>,
    /// A json5 Zenoh config on top of the service's default (as `brace-service --zenoh-config`).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Size of each pong payload (bytes); 0: the ping's payload itself. The benchmark sets it to the
    /// size of a command, so that the echo carries what the service carries both ways.
    #[arg(long, default_value_t = 0)]
    reply_bytes: usize,
}

/// Arguments of `serve`: the subset of `brace-service`'s options the benchmark uses, and the echo.
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: PathBuf,
    /// Controller.
    #[arg(long)]
    method: Method,
    /// Robot id; the keys are under brace/<robot-id>.
    #[arg(long)]
    robot_id: String,
    /// Watchdog timeout (ms).
    #[arg(long, default_value_t = 100)]
    watchdog_ms: u64,
    /// Listen endpoint(s).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh config (json5), as `brace-service --zenoh-config`.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Size of each pong of the echo on the service's session, `bench/echo-in/ping` back on
    /// `bench/echo-in/pong` (bytes; 0: the ping's payload itself).
    #[arg(long, default_value_t = 0)]
    echo_bytes: usize,
    /// Also serve a ROS 2 controller with this robot id (as a `protocol = "ros2"` controller of a
    /// `brace-service --config` file: defaults, domain 0, `/joint_states` in,
    /// `/effort_controller/commands` out; same scenario, method and watchdog) beside the native
    /// one, on the same session; that session then starts from the service's ROS 2 default
    /// (connecting to a router unless `--zenoh-config` says otherwise), as `brace-service` does.
    #[arg(long)]
    ros2_robot_id: Option<String>,
    /// Also two echoes on the service's session answering with this many bytes (a ROS command's
    /// size), for `--ros-split`: `bench/echo-ros/ping` back on `bench/echo-ros/pong` (short keys),
    /// and the ROS-shaped keys of [`crate::ros2::echo_keys`] (keys as long as the ROS controller's,
    /// subscribed exactly as it does).
    #[arg(long)]
    ros_echo_bytes: Option<usize>,
}

/// A bare Zenoh echo on a session, kept alive by this value (see [`declare_echo`]).
pub struct EchoServer {
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

/// A bare Zenoh echo on `session`: `<prefix>/ping` back on `<prefix>/pong`, encoding and
/// attachment unchanged, the payload itself (`reply_bytes` 0) or `reply_bytes` zero bytes, with
/// the service's command QoS (`RealTime`, express, `Drop`).
pub fn declare_echo(session: &Session, prefix: &str, reply_bytes: usize) -> Result<EchoServer, String> {
    declare_echo_on(session, &format!("{prefix}/ping"), &format!("{prefix}/pong"), reply_bytes)
}

/// As [`declare_echo`], subscribed to `ping` (a key expression) and answering on `pong`.
pub fn declare_echo_on(session: &Session, ping: &str, pong: &str, reply_bytes: usize) -> Result<EchoServer, String> {
    if reply_bytes > MAX_PAYLOAD {
        return Err(format!("echo reply size {reply_bytes} bytes: at most {MAX_PAYLOAD}"));
    }
    let pong = crate::measure::publisher(session, pong)?;
    let subscriber = session
        .declare_subscriber(ping.to_string())
        .callback(move |sample| {
            // A fresh buffer per pong, as the service hands Zenoh a fresh buffer per command.
            let payload = if reply_bytes == 0 { sample.payload().clone() } else { ZBytes::from(vec![0u8; reply_bytes]) };
            let mut put = pong.put(payload).encoding(sample.encoding().clone());
            if let Some(a) = sample.attachment() {
                put = put.attachment(a.clone());
            }
            let _ = put.wait();
        })
        .wait()
        .map_err(|e| format!("echo subscriber {ping}: {e}"))?;
    Ok(EchoServer { _subscriber: subscriber })
}

/// Opens a session as the service does: its embedded default, then the file, then `listen`.
fn open(zenoh_config: Option<&std::path::Path>, listen: &[String], ros2: bool) -> Result<Session, String> {
    let config = zconf::service(zenoh_config, listen, ros2).map_err(|e| with_causes(&e))?;
    zenoh::open(config).wait().map_err(|e| format!("cannot open the Zenoh session: {e}"))
}

/// Prints the line the benchmark waits for, then waits for SIGINT or SIGTERM.
fn serve_until_signal(serving: &str) -> Result<(), String> {
    println!("{serving}");
    let _ = std::io::stdout().flush();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
    rt.block_on(async {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = signal(SignalKind::terminate()).map_err(|e| e.to_string())?;
        let mut int = signal(SignalKind::interrupt()).map_err(|e| e.to_string())?;
        tokio::select! { _ = term.recv() => {}, _ = int.recv() => {} }
        Ok(())
    })
}

/// Runs the echo in its own process: `bench/echo/ping` back on `bench/echo/pong`.
pub fn echo(args: &EchoArgs) -> Result<(), String> {
    let session = open(args.zenoh_config.as_deref(), &args.listen, false)?;
    let echo = declare_echo(&session, "bench/echo", args.reply_bytes)?;
    let waited = serve_until_signal("serving echo bench/echo/ping -> bench/echo/pong");
    drop(echo);
    let _ = session.close().wait();
    waited
}

/// Runs the native controller as `brace-service` does (the library's [`ControllerService`] on
/// one session), with `--ros2-robot-id` a ROS 2 controller beside it on the same session, and an
/// echo on that session: `bench/echo-in/ping` back on `bench/echo-in/pong`.
pub fn serve(args: &ServeArgs) -> Result<(), String> {
    let controller = |robot_id: &str, ros2: bool| {
        let mut c = ControllerSettings::new(robot_id, args.scenario.clone(), args.method);
        c.watchdog = Watchdog { timeout_ms: args.watchdog_ms, ..Watchdog::default() };
        c.ros2 = ros2.then(Ros2Settings::default);
        c
    };
    let mut controllers = vec![controller(&args.robot_id, false)];
    controllers.extend(args.ros2_robot_id.as_deref().map(|id| controller(id, true)));
    let settings = ServiceSettings { controllers, zenoh_config: args.zenoh_config.clone(), listen: args.listen.clone() };
    settings.check()?;
    let session = open(settings.zenoh_config.as_deref(), &settings.listen, settings.any_ros2())?;
    let mut echoes = vec![declare_echo(&session, "bench/echo-in", args.echo_bytes)?];
    if let Some(bytes) = args.ros_echo_bytes {
        let (sub, _, pong) = crate::ros2::echo_keys()?;
        echoes.push(declare_echo(&session, "bench/echo-ros", bytes)?);
        echoes.push(declare_echo_on(&session, &sub, &pong, bytes)?);
    }
    let services = settings
        .controllers
        .iter()
        .map(|c| ControllerService::start(&session, c.clone()).map_err(|e| with_causes(&e)))
        .collect::<Result<Vec<_>, _>>()?;
    let robots = settings.controllers.iter().map(|c| c.robot_id.as_str()).collect::<Vec<_>>().join(",");
    let protocols = settings.controllers.iter().map(|c| format!("{:?}", c.protocol()).to_lowercase()).collect::<Vec<_>>().join(",");
    let waited = serve_until_signal(&format!("serving robots={robots} protocols={protocols} with an echo on bench/echo-in"));
    for s in services {
        s.stop();
    }
    drop(echoes);
    let _ = session.close().wait();
    waited
}

/// `error`, then each of its causes not already in the text.
fn with_causes(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(e) = cause {
        let more = e.to_string();
        if !text.contains(&more) {
            text = format!("{text}: {more}");
        }
        cause = e.source();
    }
    text
}
