//! The service's latency benchmark: state-to-command latency of the controller service under a
//! paced, plant-like client, against bare Zenoh echoes measured in the same run with the same
//! session config and payload sizes.
//!
//! ```sh
//! cargo run --release -p brace-service --example bench -- --duration 60
//! ```
//!
//! The benchmark starts two child processes on free loopback ports, and one client session
//! connects to both:
//! - the service: this example's `serve` subcommand, the library's `ControllerService` on one
//!   Zenoh session as `brace-service` runs it, with a bare echo on that same session
//!   (`bench/echo-in/ping` -> `bench/echo-in/pong`); with `--no-session-echo`, the shipped
//!   `brace-service` program instead (the one beside this example's directory,
//!   `target/release/brace-service` for `target/release/examples/bench`, so build it first:
//!   `cargo build --release -p brace-service --bins --examples`), or the one `--service-exe`
//!   names, for A/B runs of two builds under the same client and echo;
//! - a bare echo in its own process, this example's `echo` subcommand (`bench/echo/ping` ->
//!   `bench/echo/pong`);
//! - unless `--no-ros2`, a second controller in the service's process and session, the same
//!   scenario and method with `protocol = "ros2"` (`serve --ros2-robot-id bench-ros`, or a
//!   `--config` file with both controllers for the shipped program), no router (ros2.rs).
//!
//! Phases, in this order, in one run:
//! 1. closed loop at `--rate` for `--duration` s: the built-in plant publishes its state, the
//!    service answers, the plant holds the latest command for one period (zero-order hold; a
//!    command not there at the next tick is waited for, at most 50 ms);
//!    latency = command received - state sent (same process, same monotonic clock). The same state
//!    goes to the ROS 2 controller as a CDR JointState, its Float64MultiArray timed the same way:
//!    one path at the tick, the other a quarter of a period later, native first in even periods
//!    and ROS first in odd ones, so each path has each slot equally often (ROS - native is printed
//!    overall, per slot and paired state by state; ros2.rs). In the rest of the period the same
//!    bytes go to the echoes (two slots, their order alternating), which answer each with a payload
//!    of a command's size, so the floors are measured at the same rate, with the same payload
//!    sizes both ways, QoS (priority `RealTime`, express, `Drop`), encoding and session config
//!    (`--zenoh-config` applies to every session), interleaved. The echo in the service's session
//!    shares the service's process, Zenoh runtime and threads: the overhead above it is what the
//!    service's callback adds; the echo in its own process is the floor of a second, idle process
//!    (`--ros-split` adds two echoes on the service's session with ROS payload sizes, one on short
//!    keys and one on ROS-shaped long keys);
//! 2. rate search: the states of phase 1 replayed open loop at increasing rates for
//!    `--search-duration` s each; the highest rate at which every state got its command.
//!
//! A state counts as lost when no command (or pong) with its sequence number arrived by the end of
//! a 500 ms drain after the last send. The controller step (`Engine::accept`: checks, advance and
//! outputs) is timed three ways for the comparison "overhead above the echo": in this process back
//! to back on the same states, in this process one per period with the thread asleep in between,
//! and inside the service during phase 1 (its status, once a second: the callback time and the
//! step within it). A paced step is slower than a back-to-back one (caches and branch predictors
//! cold after a millisecond of other work, the CPU clock): the paced figure is the honest one.

mod command;
mod echo;
mod measure;
mod process;
mod ros2;

use brace_control::controllers::Method;
use brace_control::scenario::Scenario;
use brace_service::codec::Format;
use brace_service::zconf;
use clap::{Args, Parser, Subcommand};
use measure::{closed_loop, replay, step_time, Echo, Figures, ServiceSide, Setup};
use process::{free_port, ChildProcess};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Arguments of the benchmark.
#[derive(Args, Debug)]
struct BenchArgs {
    /// Scenario of the controller under test.
    #[arg(long, default_value = "robots/scenarios/heavy-lift.toml")]
    scenario: PathBuf,
    /// Controller.
    #[arg(long, default_value = "proposed-descent")]
    method: Method,
    /// State rate (Hz) of the echo and closed-loop phases.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Length of the echo and closed-loop phases (s); 60 for the figures, a few for CI.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Rates (Hz) tried by the loss-free search, comma-separated, in order ("" or "none": no search).
    #[arg(long, value_parser = parse_rates, default_value = "1000,2000,5000,10000,20000")]
    search_rates: Rates,
    /// Length of each rate in the search (s).
    #[arg(long, default_value_t = 3.0)]
    search_duration: f64,
    /// Payload encoding of states and commands: zenoh-ext (the hot path) or json.
    #[arg(long, default_value = "zenoh-ext")]
    encoding: String,
    /// Also write the figures as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// A json5 Zenoh config applied on top of the defaults of all three sessions (service, echo,
    /// client), e.g. controller-service/config/lowlatency.json5; the comparison stays fair.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Measure the shipped `brace-service` program, without the echo on the service's session:
    /// the one beside this example's directory (e.g. target/release/brace-service).
    #[arg(long)]
    no_session_echo: bool,
    /// Measure this service program instead (implies --no-session-echo), for A/B runs of two
    /// builds under the same client and echo.
    #[arg(long)]
    service_exe: Option<PathBuf>,
    /// Leave out the ROS 2 path (a second service process with `--protocol ros2`, measured in the
    /// same closed loop; see ros2.rs).
    #[arg(long)]
    no_ros2: bool,
    /// Split the ROS 2 - native gap: two more echoes on the service's session, answering with a
    /// ROS command's size and pinged with the CDR JointState, one on short keys
    /// (`bench/echo-ros/...`), one on keys as long as the ROS controller's, subscribed exactly as
    /// it does (ros2.rs, `echo_keys`); with the echo on the service's session (native
    /// keys and sizes) this separates the payload sizes from the keys. The four echoes then share
    /// the two echo slots, each pinged every other period.
    #[arg(long)]
    ros_split: bool,
}

/// The service's latency benchmark: a paced, plant-like client against the controller service
/// and bare Zenoh echoes (the method: controller-service/examples/bench/main.rs), and the child
/// processes it starts.
#[derive(Parser, Debug)]
#[command(name = "bench", args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Mode>,
    #[command(flatten)]
    bench: BenchArgs,
}

#[derive(Subcommand, Debug)]
enum Mode {
    /// A bare Zenoh echo (the benchmark's floor): republishes `bench/echo/ping` on `bench/echo/pong`.
    Echo(echo::EchoArgs),
    /// One controller as `brace-service` runs it, with an echo on its session.
    Serve(echo::ServeArgs),
}

fn main() -> ExitCode {
    brace_service::init_logging();
    let cli = Cli::parse();
    let result = match &cli.command {
        None => run(&cli.bench),
        Some(Mode::Echo(args)) => echo::echo(args),
        Some(Mode::Serve(args)) => echo::serve(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// The rates of `--search-rates`.
#[derive(Clone, Debug)]
struct Rates(Vec<f64>);

fn parse_rates(text: &str) -> Result<Rates, String> {
    let text = text.trim();
    if text.is_empty() || text == "none" {
        return Ok(Rates(Vec::new()));
    }
    text.split(',')
        .map(|r| r.trim().parse::<f64>().map_err(|e| format!("{r:?} is not a rate in Hz ({e})")))
        .collect::<Result<_, _>>()
        .map(Rates)
}

/// Runs the benchmark.
fn run(args: &BenchArgs) -> Result<(), String> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0) {
        return Err(format!("--rate {}: expected 0 < rate <= 100000 Hz", args.rate));
    }
    if !(args.duration > 0.0 && args.duration <= 3600.0 && args.search_duration > 0.0 && args.search_duration <= 600.0) {
        return Err("--duration must be in (0, 3600] s and --search-duration in (0, 600] s".into());
    }
    let format = match args.encoding.as_str() {
        "zenoh-ext" => Format::ZenohExt,
        "json" => Format::Json,
        other => return Err(format!("--encoding {other}: expected zenoh-ext or json")),
    };
    let scenario = Scenario::load(&args.scenario).map_err(|e| e.to_string())?;
    let setup = Setup::new(scenario, format);
    let command_bytes = setup.command_bytes(args.method)?;
    let me = std::env::current_exe().map_err(|e| format!("current_exe: {e}"))?;
    // The program under test: this example's `serve` with the echo on the service's session, or
    // the shipped service without it. Unless --no-ros2 it serves two controllers on one session:
    // the native one (`bench`) and a ROS 2 one (`bench-ros`, see ros2.rs).
    let session_echo = !args.no_session_echo && args.service_exe.is_none();
    let ros_split = args.ros_split && session_echo && !args.no_ros2;
    if args.ros_split && !ros_split {
        return Err("--ros-split needs the ROS 2 path and this example's serve (not --no-ros2, --no-session-echo or --service-exe)".into());
    }
    let service_exe = if session_echo { me.clone() } else { process::service_exe(args.service_exe.as_deref())? };
    let service_label = if session_echo {
        "the library's ControllerService, an echo on its session (this example's serve)".to_string()
    } else {
        service_exe.display().to_string()
    };
    let (p_service, p_echo) = (free_port()?, free_port()?);
    let scenario_arg = args.scenario.display().to_string();
    let config_arg: Vec<String> = match &args.zenoh_config {
        Some(path) => vec!["--zenoh-config".into(), path.display().to_string()],
        None => Vec::new(),
    };
    let listen = format!("tcp/127.0.0.1:{p_service}");
    // With the ROS 2 controller the service's session starts from the ROS 2 default, which
    // connects to a router: its Zenoh config is --zenoh-config (if given) with `connect.endpoints`
    // emptied (the client connects to its listen endpoint directly), in a file of our own.
    let temp = |what: &str| ros2::TempFile(std::env::temp_dir().join(format!("brace-bench-{what}-{}", std::process::id())));
    let mut temp_files = Vec::new();
    let service_config_arg: Vec<String> = if args.no_ros2 {
        config_arg.clone()
    } else {
        let file = temp("zenoh.json5");
        ros2::zenoh_config(args.zenoh_config.as_deref(), &file.0)?;
        let arg = vec!["--zenoh-config".to_string(), file.0.display().to_string()];
        temp_files.push(file);
        arg
    };
    // Watchdog 5 s: longer than the in-process step timing between the phases (the service would
    // otherwise go stale there, harmless but noisy).
    let controller_args: Vec<String> =
        ["--scenario", &scenario_arg, "--method", args.method.name(), "--robot-id", "bench", "--watchdog-ms", "5000"]
            .map(String::from)
            .into();
    let mut service_args: Vec<String> = if session_echo {
        let mut v = vec!["serve".to_string(), "--echo-bytes".into(), command_bytes.to_string()];
        v.extend(controller_args);
        if !args.no_ros2 {
            v.extend(["--ros2-robot-id".to_string(), ros2::ROBOT_ID.into()]);
        }
        if ros_split {
            v.extend(["--ros-echo-bytes".to_string(), ros2::command_bytes(setup.joint_names().len()).to_string()]);
        }
        v
    } else if args.no_ros2 {
        controller_args
    } else {
        // The shipped program serves several controllers from a service config file.
        let file = temp("service.toml");
        let scenario = std::fs::canonicalize(&args.scenario).map_err(|e| format!("{}: {e}", args.scenario.display()))?;
        std::fs::write(&file.0, ros2::service_file(&scenario, args.method.name(), 5000))
            .map_err(|e| format!("{}: {e}", file.0.display()))?;
        let arg = vec!["--config".to_string(), file.0.display().to_string()];
        temp_files.push(file);
        arg
    };
    service_args.extend(["--listen".to_string(), listen]);
    service_args.extend(service_config_arg);
    let _service = ChildProcess::start(&service_exe, &service_args, "the service")?;
    let echo_args: Vec<String> =
        ["echo".to_string(), "--listen".into(), format!("tcp/127.0.0.1:{p_echo}"), "--reply-bytes".into(), command_bytes.to_string()]
            .into_iter()
            .chain(config_arg.iter().cloned())
            .collect();
    let _echo = ChildProcess::start(&me, &echo_args, "the echo")?;
    let endpoints = vec![format!("tcp/127.0.0.1:{p_service}"), format!("tcp/127.0.0.1:{p_echo}")];
    let with_ros = !args.no_ros2;
    let extra = format!("{{ connect: {{ endpoints: {} }} }}", serde_json::to_string(&endpoints).expect("strings serialise"));
    let mut client = zconf::client(p_service, Some(&extra)).map_err(|e| e.to_string())?;
    if let Some(path) = &args.zenoh_config {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        zconf::overlay(&mut client, &text, &path.display().to_string()).map_err(|e| e.to_string())?;
    }
    let session = zenoh::open(client).wait().map_err(|e| format!("client session: {e}"))?;
    // Wait until the services answer.
    let deadline = Instant::now() + Duration::from_secs(20);
    let robots: &[&str] = if with_ros { &["bench", ros2::ROBOT_ID] } else { &["bench"] };
    for robot in robots {
        loop {
            let replies = session.get(format!("brace/{robot}/config")).timeout(Duration::from_secs(1)).wait().map_err(|e| e.to_string())?;
            if replies.recv().is_ok_and(|r| r.result().is_ok()) {
                break;
            }
            if Instant::now() > deadline {
                return Err(format!("the service {robot} did not answer within 20 s"));
            }
        }
    }

    let count = (args.duration * args.rate).round().max(1.0) as usize;
    println!(
        "service bench: {} {}, {} Hz for {} s, {} payloads; one client session, loopback TCP, child processes",
        setup.scenario.name, args.method, args.rate, args.duration, args.encoding
    );
    println!("service measured: {service_label}");
    if with_ros {
        println!(
            "ROS 2 path: a second controller in the same service process and session, protocol ros2, JointState (CDR) in, \
             Float64MultiArray out; each period one path's state at the tick and the other's a quarter of a period later, \
             native first in even periods, ROS 2 first in odd ones"
        );
    }
    // The service's own figures (status, once a second): time in its callback, paced step.
    let (status_tx, status_rx) = mpsc::channel::<serde_json::Value>();
    let status_sub = session
        .declare_subscriber("brace/bench/status")
        .callback(move |sample| {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes()) {
                let _ = status_tx.send(v);
            }
        })
        .wait()
        .map_err(|e| format!("status subscriber: {e}"))?;
    let (ros_status_tx, ros_status_rx) = mpsc::channel::<serde_json::Value>();
    let ros_status_sub = if with_ros {
        Some(
            session
                .declare_subscriber(format!("brace/{}/status", ros2::ROBOT_ID))
                .callback(move |sample| {
                    if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&sample.payload().to_bytes()) {
                        let _ = ros_status_tx.send(v);
                    }
                })
                .wait()
                .map_err(|e| format!("ROS 2 status subscriber: {e}"))?,
        )
    } else {
        None
    };
    let mut ros_probe = if with_ros { Some(ros2::RosProbe::new(&session, &ros2::wire()?, count)?) } else { None };
    // Phase 2 first produces the states; the echo then sends the same bytes.
    let mut echoes = vec![Echo::at("bench/echo", "zenoh echo, own process")];
    if session_echo {
        echoes.push(Echo::at("bench/echo-in", "zenoh echo, service's session"));
    }
    if ros_split {
        let (_, ping, pong) = ros2::echo_keys()?;
        let short = Echo { cdr: true, ..Echo::at("bench/echo-ros", "echo, session, ROS sizes") };
        echoes.extend([short, Echo { ping, pong, label: "echo, session, ROS keys+sizes", cdr: true }]);
    }
    let measured = closed_loop(&session, &setup, args.rate, count, &echoes, ros_probe.as_mut())?;
    let ros = ros_probe.as_ref().map(|p| p.compare(args.rate, &measured.sent, &measured.got, &measured.efforts));
    let (service, floors, states) = (measured.service, measured.floors, measured.states);
    let echo = floors[0].clone();
    let session_floor = floors.get(1).cloned();
    drop(status_sub);
    drop(ros_status_sub);
    let inside = ServiceSide::from_statuses(status_rx.try_iter());
    let ros = ros.map(|c| (c, ServiceSide::from_statuses(ros_status_rx.try_iter())));
    drop(ros_probe);
    let state_bytes = states.first().map_or(0, Vec::len);
    let (step_median, step_p99) = step_time(&setup, args.method, &states, None, usize::MAX)?;
    let (slept_median, slept_p99) = step_time(&setup, args.method, &states, Some(Duration::from_secs_f64(1.0 / args.rate)), 2000)?;
    let mut search = Vec::new();
    let mut stamp0 = (count as i64 + 10) * (1e9 / args.rate).round() as i64;
    let mut seq0 = count as u64 + 10;
    for &rate in &args.search_rates.0 {
        if !(rate > 0.0 && rate <= 100_000.0) {
            return Err(format!("--search-rates: {rate} Hz is outside (0, 100000]"));
        }
        // A reset first: the clock restarts, so the replayed stamps start after nothing.
        let replies = session.get("brace/bench/reset").timeout(Duration::from_secs(5)).wait().map_err(|e| e.to_string())?;
        let _ = replies.recv();
        let n = (args.search_duration * rate).round().max(1.0) as usize;
        let f = replay(&session, &setup, &states, rate, n, stamp0, seq0)?;
        stamp0 += n as i64 * (1e9 / rate).round().max(1.0) as i64 + 1_000_000;
        seq0 += n as u64 + 10;
        let lost = f.lost;
        search.push(f);
        if lost > 0 {
            break;
        }
    }

    println!("latency = answer received (first thing in the receiving callback) - state (or ping) sent (just before the put), one process, one clock");
    println!("{:<28} {:>8} {:>8} {:>6} {:>10} {:>10} {:>10}", "path", "sent", "received", "lost", "median_us", "p99_us", "max_us");
    let slots = ros.iter().flat_map(|r| r.0.native_slot.iter().chain(&r.0.ros_slot));
    for f in floors.iter().chain([&service]).chain(ros.iter().map(|r| &r.0.ros)).chain(slots).chain(search.iter()) {
        let label = if f.path == "service open loop" { format!("{} {} Hz", f.path, f.rate_hz) } else { f.path.clone() };
        println!("{:<28} {:>8} {:>8} {:>6} {:>10.1} {:>10.1} {:>10.1}", label, f.sent, f.received, f.lost, f.median_us, f.p99_us, f.max_us);
    }
    println!("state payload {state_bytes} bytes, command {command_bytes} bytes; the echo answers each ping with {command_bytes} bytes");
    println!("controller step in-process, back to back (Engine::accept): median {step_median:.1} us, p99 {step_p99:.1} us");
    println!(
        "controller step in-process, one per period, asleep in between (2000 steps): median {slept_median:.1} us, p99 {slept_p99:.1} us"
    );
    println!(
        "inside the service, paced (status, {} windows of 1024): callback median {:.1} us (p99 {:.1}), controller step median {:.1} us (p99 {:.1})",
        inside.windows, inside.callback_median_us, inside.callback_p99_us, inside.step_median_us, inside.step_p99_us
    );
    println!(
        "target: median overhead <= controller step + 20 us = {:.1} us with the back-to-back step, {:.1} us with the service's paced step; p99 {:.1} us (target <= 1000 us)",
        step_median + 20.0,
        inside.step_median_us + 20.0,
        service.p99_us
    );
    for f in &floors {
        let over = service.median_us - f.median_us;
        let verdict = |limit: f64| if over <= limit { "met" } else { "missed" };
        println!(
            "overhead above the {}: median {over:.1} us ({} with the back-to-back step, {} with the paced step)",
            f.path,
            verdict(step_median + 20.0),
            verdict(inside.step_median_us + 20.0)
        );
    }
    if let Some((c, ros_inside)) = &ros {
        let r = &c.ros;
        let verdict = if r.median_us - service.median_us <= 5.0 { "met" } else { "missed" };
        println!(
            "ROS 2 - native (same run, same process, same states, slots alternated): median {:+.1} us ({:.3}x), p99 {:+.1} us, max {:+.1} us; target median within 5 us: {verdict}",
            r.median_us - service.median_us,
            r.median_us / service.median_us,
            r.p99_us - service.p99_us,
            r.max_us - service.max_us
        );
        let [n0, n1] = &c.native_slot;
        let [r0, r1] = &c.ros_slot;
        println!(
            "ROS 2 - native by slot: first in period {:+.1} us, a slot later {:+.1} us; a slot later - first: native {:+.1} us, ROS 2 {:+.1} us; \
             paired, state by state (median of ROS - native, {} states): {:+.1} us",
            r0.median_us - n0.median_us,
            r1.median_us - n1.median_us,
            n1.median_us - n0.median_us,
            r1.median_us - r0.median_us,
            c.paired,
            c.paired_median_us
        );
        let a = &c.agreement;
        let first_loss = a.first_loss.map_or("none".to_string(), |k| format!("state {k}"));
        println!(
            "ROS 2 commands equal to the native command to the same state, to the bit: {} of {}; before the first state unanswered on either path ({first_loss}) {} not equal (must be 0); \
             after it {} within 1e-9 (a controller missed a state: its history diverged), {} differ more (left out), {} without a native command; \
             numbering re-synced {} times (ROS states lost before the service)",
            a.equal,
            a.equal + a.rounding + a.differ + a.unmatched,
            a.unequal_before_loss,
            a.rounding,
            a.differ,
            a.unmatched,
            a.resyncs
        );
        if let Ok([(nm, np), (rm, rp)]) = ros2::decode_time(setup.format, &states, setup.joint_names()) {
            println!(
                "decoding a state in-process, back to back: native {} median {nm:.2} us (p99 {np:.2}), ROS 2 CDR median {rm:.2} us (p99 {rp:.2})",
                args.encoding
            );
        }
        println!(
            "inside the service, ROS 2 controller ({} windows): callback median {:.1} us (p99 {:.1}), controller step median {:.1} us (p99 {:.1}); native: callback median {:.1} us (p99 {:.1}), step {:.1} us",
            ros_inside.windows,
            ros_inside.callback_median_us,
            ros_inside.callback_p99_us,
            ros_inside.step_median_us,
            ros_inside.step_p99_us,
            inside.callback_median_us,
            inside.callback_p99_us,
            inside.step_median_us
        );
    }
    let best = search.iter().filter(|f| f.lost == 0).map(|f| f.rate_hz).reduce(f64::max);
    let best = best.map_or("none of the rates tried".to_string(), |r| format!("{r} Hz"));
    match search.iter().find(|f| f.lost > 0) {
        Some(f) => println!("highest loss-free rate: {best} ({} Hz lost {} of {})", f.rate_hz, f.lost, f.sent),
        None if !search.is_empty() => println!("highest loss-free rate: {best} (the highest tried)"),
        None => {}
    }
    if let Some(path) = &args.json {
        #[derive(Serialize)]
        struct Out<'a> {
            scenario: &'a str,
            service_program: &'a str,
            method: &'a str,
            encoding: &'a str,
            state_bytes: usize,
            echo: &'a Figures,
            session_echo: Option<&'a Figures>,
            service: &'a Figures,
            command_bytes: usize,
            step_median_us: f64,
            step_p99_us: f64,
            paced_step_median_us: f64,
            paced_step_p99_us: f64,
            inside: &'a ServiceSide,
            search: &'a [Figures],
            ros2: Option<&'a ros2::Comparison>,
            ros2_inside: Option<&'a ServiceSide>,
            ros2_minus_native_median_us: Option<f64>,
            ros2_minus_native_p99_us: Option<f64>,
        }
        let out = Out {
            scenario: &setup.scenario.name,
            service_program: &service_label,
            method: args.method.name(),
            encoding: &args.encoding,
            state_bytes,
            echo: &echo,
            session_echo: session_floor.as_ref(),
            service: &service,
            command_bytes,
            step_median_us: step_median,
            step_p99_us: step_p99,
            paced_step_median_us: slept_median,
            paced_step_p99_us: slept_p99,
            inside: &inside,
            search: &search,
            ros2: ros.as_ref().map(|r| &r.0),
            ros2_inside: ros.as_ref().map(|r| &r.1),
            ros2_minus_native_median_us: ros.as_ref().map(|r| r.0.ros.median_us - service.median_us),
            ros2_minus_native_p99_us: ros.as_ref().map(|r| r.0.ros.p99_us - service.p99_us),
        };
        std::fs::write(path, serde_json::to_string_pretty(&out).expect("figures serialise"))
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Err(e) = session.close().wait() {
        tracing::warn!("closing: {e}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_rates;

    #[test]
    fn search_rates_parse_lists_none_and_refuse_junk() {
        assert_eq!(parse_rates("1000, 2000,5000").unwrap().0, vec![1000.0, 2000.0, 5000.0]);
        assert!(parse_rates("").unwrap().0.is_empty());
        assert!(parse_rates("none").unwrap().0.is_empty());
        let e = parse_rates("1000,fast").unwrap_err();
        assert!(e.contains("\"fast\""), "{e}");
    }
}
