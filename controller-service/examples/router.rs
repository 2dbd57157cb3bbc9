//! A Zenoh router for tests and for trying the ROS 2 mode without a ROS installation: the zenoh
//! library's own router mode (the routing `zenohd` and `rmw_zenohd` run), opened with the given
//! listen endpoints, multicast scouting and gossip off, nothing else.
//!
//! ```text
//! cargo run --release -p brace-service --example router -- --listen tcp/127.0.0.1:7447
//! ```
//!
//! Prints `router listening=<endpoints> zid=<id>` once the session is open, then runs until
//! SIGINT or SIGTERM (exit 0). Exit 1 with the cause when the session cannot be opened (an
//! endpoint in use); 2 on a usage error.

use std::process::ExitCode;
use zenoh::Wait;

fn usage() -> ExitCode {
    eprintln!("usage: router --listen ENDPOINT [--listen ENDPOINT ...] [--lease-ms MS]");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    brace_service::init_logging();
    let mut listen = Vec::new();
    let mut lease_ms: Option<u64> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match (a.as_str(), args.next()) {
            ("--listen", Some(e)) => listen.push(e),
            ("--lease-ms", Some(v)) => match v.parse::<u64>() {
                Ok(ms) if (100..=600_000).contains(&ms) => lease_ms = Some(ms),
                _ => {
                    eprintln!("error: --lease-ms {v:?}: expected 100 to 600000");
                    return usage();
                }
            },
            _ => return usage(),
        }
    }
    if listen.is_empty() {
        return usage();
    }
    let mut config = zenoh::Config::default();
    let set = |config: &mut zenoh::Config, key: &str, json: String| {
        config.insert_json5(key, &json).map_err(|e| format!("config {key} = {json}: {e}"))
    };
    let result = (|| -> Result<(), String> {
        set(&mut config, "mode", "\"router\"".into())?;
        set(&mut config, "listen/endpoints", serde_json::to_string(&listen).expect("strings"))?;
        set(&mut config, "connect/endpoints", "[]".into())?;
        set(&mut config, "scouting/multicast/enabled", "false".into())?;
        set(&mut config, "scouting/gossip/enabled", "false".into())?;
        if let Some(ms) = lease_ms {
            set(&mut config, "transport/link/tx/lease", ms.to_string())?;
        }
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| e.to_string())?;
        let (mut term, mut int) = {
            use tokio::signal::unix::{signal, SignalKind};
            let _in = rt.enter();
            (signal(SignalKind::terminate()).map_err(|e| e.to_string())?, signal(SignalKind::interrupt()).map_err(|e| e.to_string())?)
        };
        let session = zenoh::open(config).wait().map_err(|e| format!("cannot open the router session: {e}"))?;
        println!("router listening={} zid={}", listen.join(","), session.zid());
        use std::io::Write;
        let _ = std::io::stdout().flush();
        rt.block_on(async {
            tokio::select! {
                _ = term.recv() => {}
                _ = int.recv() => {}
            }
        });
        session.close().wait().map_err(|e| format!("closing: {e}"))?;
        println!("stopped");
        Ok(())
    })();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
