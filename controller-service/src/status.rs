//! The status a controller publishes on `.../status` (JSON), on change and periodically.

use serde::Serialize;
use std::time::{SystemTime, UNIX_EPOCH};

/// Where a controller is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum State {
    /// Started or reset; no state accepted yet.
    Waiting,
    /// States arrive and get commands.
    Running,
    /// No state for longer than the watchdog timeout; nothing is published on `.../command`.
    Stale,
    /// The last input was refused (see `last_error`); the next valid state returns to `running`.
    Error,
    /// Shutting down (the last status before the liveliness token goes).
    Stopped,
}

/// A refused input.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LastError {
    /// Where it came in: `state`, `step`, `config`, `reference`, `wrench`.
    pub source: &'static str,
    /// The payload field.
    pub field: String,
    /// What is wrong.
    pub message: String,
    /// The refused message's sequence number, when it could be read.
    pub seq: Option<u64>,
    /// Wall-clock time of the refusal (ns since the Unix epoch).
    pub time_ns: i64,
}

/// Counters since start.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Counters {
    /// Samples received on `.../state`.
    pub states_received: u64,
    /// Commands handed to Zenoh on `.../command`, one per accepted state (whether each arrived is
    /// for the subscriber to count: Zenoh drops under congestion and a peer may be gone).
    pub commands_sent: u64,
    /// States refused (each has an error, none a command).
    pub states_rejected: u64,
    /// `step` queries answered with a command.
    pub steps_answered: u64,
    /// `step` queries answered with an error.
    pub steps_rejected: u64,
    /// Times the watchdog fired.
    pub stale_events: u64,
    /// Successful `config` changes.
    pub config_changes: u64,
    /// Resets.
    pub resets: u64,
}

/// Service-side latency: from a state's arrival in the service to its command handed to Zenoh.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LatencyStats {
    /// Samples in the window (the last 1024 commands).
    pub window: usize,
    /// Median (us).
    pub median_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Largest (us).
    pub max_us: f64,
}

/// The last `N` latencies.
pub struct LatencyRing {
    values: Vec<u64>,
    next: usize,
}

impl LatencyRing {
    const N: usize = 1024;

    /// Empty.
    pub fn new() -> Self {
        Self { values: Vec::with_capacity(Self::N), next: 0 }
    }

    /// Records one latency (ns).
    pub fn push(&mut self, ns: u64) {
        if self.values.len() < Self::N {
            self.values.push(ns);
        } else {
            self.values[self.next] = ns;
        }
        self.next = (self.next + 1) % Self::N;
    }

    /// The window's values (ns), in no particular order ([`LatencyStats::of`] a copy for the
    /// statistics).
    pub fn values(&self) -> &[u64] {
        &self.values
    }
}

impl LatencyStats {
    /// Median, p99 and max of `values` (ns; sorted in place).
    pub fn of(values: &mut [u64]) -> LatencyStats {
        if values.is_empty() {
            return LatencyStats::default();
        }
        values.sort_unstable();
        let n = values.len();
        let at = |q: f64| values[((q * (n - 1) as f64).round() as usize).min(n - 1)] as f64 * 1e-3;
        LatencyStats { window: n, median_us: at(0.5), p99_us: at(0.99), max_us: values[n - 1] as f64 * 1e-3 }
    }
}

impl Default for LatencyRing {
    fn default() -> Self {
        Self::new()
    }
}

/// The published status.
#[derive(Clone, Debug, Serialize)]
pub struct Status {
    /// Robot id.
    pub robot_id: String,
    /// Key prefix.
    pub key_prefix: String,
    /// Method.
    pub method: String,
    /// State.
    pub state: State,
    /// The last refused input, if any.
    pub last_error: Option<LastError>,
    /// Sequence number of the last accepted state.
    pub last_seq: Option<u64>,
    /// Stamp of the last accepted state (ns).
    pub last_stamp_ns: Option<i64>,
    /// Wall-clock time at which the last state was accepted (ns since the Unix epoch).
    pub last_accepted_time_ns: Option<i64>,
    /// Trajectory time of the last accepted state (s).
    pub trajectory_time_s: f64,
    /// Wall-clock time of this status (ns since the Unix epoch).
    pub time_ns: i64,
    /// Watchdog timeout (ms).
    pub watchdog_timeout_ms: u64,
    /// Counters.
    pub counters: Counters,
    /// Service-side latency: from a state's (or step query's) arrival in the service's Zenoh
    /// callback to its command handed to Zenoh, over the last 1024 answers.
    pub latency: LatencyStats,
    /// Time of the controller step alone (`Engine::accept`: checks, reorder, advance, outputs)
    /// inside those answers, over the same window: the step as paced by the real loop (caches
    /// and CPU clock as the loop leaves them), often slower than a back-to-back benchmark.
    pub step: LatencyStats,
}

/// Nanoseconds since the Unix epoch.
pub fn now_ns() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_statistics() {
        let mut r = LatencyRing::new();
        assert_eq!(LatencyStats::of(&mut r.values().to_vec()).window, 0);
        for i in 1..=2000u64 {
            r.push(i * 1000);
        }
        let s = LatencyStats::of(&mut r.values().to_vec());
        assert_eq!(s.window, 1024);
        assert_eq!(s.max_us, 2000.0);
        // The window holds 977..=2000 us.
        assert!((s.median_us - 1488.0).abs() <= 1.0, "{s:?}");
        assert!((s.p99_us - 1990.0).abs() <= 1.0, "{s:?}");
    }
}
