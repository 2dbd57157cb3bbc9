//! One controller behind the service: the shared runtime plus the service's own bookkeeping (the
//! stamp clock, joint reordering by name, the watchdog's resume rule). No Zenoh here.
//!
//! Time: the trajectory clock is `t = (stamp - first_stamp - paused) / 1e9` s, where `first_stamp`
//! is the stamp of the first state accepted after start or reset and `paused` the time spent stale
//! (see [`Engine::paused_after_stale`]). A state whose stamp is not greater than the last accepted one
//! is refused. Before computing the answer to a new state, the runtime is advanced over
//! `[t_prev, t]`: the previous answer becomes the controller's memory and the virtual joints are
//! integrated over the real elapsed time. The step is a transaction (`Runtime::step`): a state the
//! controller fails on (a non-finite torque, say) leaves the engine and the runtime as they were,
//! and the next valid state gets the answer it would have got had the failed one never come.

use crate::codec::{FieldError, JointState};
use crate::command::Command;
use brace_control::controllers::Method;
pub use brace_control::runtime;
use brace_control::scenario::ControllerSetup;
use runtime::{ExternalReference, Runtime, RuntimeError, RuntimeOptions, Variability};

/// Why a state or a change was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// A payload field is wrong; the controller is unchanged.
    #[error(transparent)]
    Input(#[from] FieldError),
    /// The controller failed on valid input (no torque is published).
    #[error("controller: {0}")]
    Controller(String),
}

impl EngineError {
    /// The field the error names (`controller` for a controller failure).
    pub fn field(&self) -> &str {
        match self {
            EngineError::Input(e) => &e.field,
            EngineError::Controller(_) => "controller",
        }
    }
}

/// The largest step of the trajectory clock between two accepted states (ns): one hour. A stamp
/// further ahead (after the stale rule has taken out a watchdog gap) is refused as `stamp_ns`
/// rather than handed to the runtime as a step it cannot take.
pub const MAX_CLOCK_STEP_NS: i64 = 3_600_000_000_000;
/// The largest gap between the stamps of two accepted states (ns), whatever the stale rule takes
/// out: one day. A plant paused longer, or a stamp far in the future, is refused as `stamp_ns`
/// until a reset starts a new clock (a stamp near `i64::MAX` would otherwise lock every later
/// state out).
pub const MAX_STAMP_GAP_NS: i64 = 86_400_000_000_000;

/// The refusal of `stamp` as too far after `last`, naming the limit (`limit_ns`) it passes.
fn too_far_after(stamp: i64, last: i64, limit_ns: i64) -> EngineError {
    FieldError::new(
        "stamp_ns",
        format!(
            "{stamp} is {:.3e} s after the last accepted stamp {last}; at most {} s between states (reset to start a new clock)",
            (stamp as f64 - last as f64) * 1e-9,
            limit_ns / 1_000_000_000
        ),
    )
    .into()
}

/// The stamp clock.
#[derive(Clone, Copy, Debug, Default)]
struct Clock {
    first: Option<i64>,
    last: Option<i64>,
    paused_ns: i64,
    last_time: f64,
}

/// A controller with its clock.
pub struct Engine {
    runtime: Runtime,
    joints: Vec<String>,
    order: Vec<usize>,
    /// The name list `order` was computed for (a plant sends the same list every time: it is
    /// matched once per layout, then compared).
    layout: Vec<String>,
    q: Vec<f64>,
    qd: Vec<f64>,
    clock: Clock,
    period_ns: i64,
    reference_stamp: Option<i64>,
    wrench_stamp: Option<i64>,
    /// The last command (buffers reused).
    pub command: Command,
}

impl Engine {
    /// A controller built from a scenario's `setup`.
    pub fn new(setup: &ControllerSetup, options: RuntimeOptions) -> Result<Engine, String> {
        let runtime = Runtime::new(setup, options).map_err(|e| e.to_string())?;
        let joints = runtime.physical_joints().to_vec();
        let n = joints.len();
        let nv = runtime.virtual_joints().len();
        let command = Command::new(joints.clone(), nv);
        Ok(Engine {
            runtime,
            order: (0..n).collect(),
            layout: joints.clone(),
            q: vec![0.0; n],
            qd: vec![0.0; n],
            joints,
            clock: Clock::default(),
            period_ns: (1e9 / setup.control_rate).round() as i64,
            reference_stamp: None,
            wrench_stamp: None,
            command,
        })
    }

    /// The runtime (read-only).
    pub fn runtime(&self) -> &Runtime {
        &self.runtime
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.runtime.method()
    }

    /// Physical joints, chain order.
    pub fn joints(&self) -> &[String] {
        &self.joints
    }

    /// The last accepted stamp.
    pub fn last_stamp(&self) -> Option<i64> {
        self.clock.last
    }

    /// The trajectory time of the last accepted state (s).
    pub fn last_time(&self) -> f64 {
        self.clock.last_time
    }

    /// Maps `state.name` onto the chain order into `self.order` (`order[k]` = index in the message
    /// of joint k), or names the problem.
    fn match_names(&mut self, state: &JointState) -> Result<(), FieldError> {
        let n = self.joints.len();
        if state.name == self.layout {
            return Ok(());
        }
        let list = || self.joints.join(", ");
        for (i, name) in state.name.iter().enumerate() {
            if !self.joints.contains(name) {
                return Err(FieldError::new(format!("name[{i}]"), format!("unknown joint '{name}'; the joints are {}", list())));
            }
            if state.name[..i].contains(name) {
                return Err(FieldError::new(format!("name[{i}]"), format!("joint '{name}' appears twice")));
            }
        }
        if state.name.len() != n {
            let missing: Vec<&str> = self.joints.iter().filter(|j| !state.name.contains(j)).map(String::as_str).collect();
            return Err(FieldError::new("name", format!("{} joints, expected {n}; missing {}", state.name.len(), missing.join(", "))));
        }
        for (k, joint) in self.joints.iter().enumerate() {
            self.order[k] = state.name.iter().position(|s| s == joint).expect("checked above");
        }
        // Reuses the strings' buffers: allocates only when a longer layout comes.
        self.layout.resize_with(n, String::new);
        for (slot, name) in self.layout.iter_mut().zip(&state.name) {
            slot.clone_from(name);
        }
        Ok(())
    }

    /// The answer to one state: checks it fully (nothing changes on an input error), advances the
    /// runtime over the time since the last accepted state, computes the command into
    /// `self.command`.
    ///
    /// `resume` applies the watchdog's resume rule ([`Engine::paused_after_stale`]) once the state
    /// has passed every check.
    pub fn accept(&mut self, state: &JointState, resume: bool) -> Result<&Command, EngineError> {
        state.check_shape()?;
        if let Some(last) = self.clock.last {
            if state.stamp_ns <= last {
                return Err(FieldError::new("stamp_ns", format!("{} is not after the last accepted stamp {last}", state.stamp_ns)).into());
            }
            if state.stamp_ns.checked_sub(last).is_none_or(|gap| gap > MAX_STAMP_GAP_NS) {
                return Err(too_far_after(state.stamp_ns, last, MAX_STAMP_GAP_NS));
            }
        }
        self.match_names(state)?;
        let wrench = match &state.wrench {
            Some(_) if !self.runtime.options().external_wrench => {
                return Err(
                    FieldError::new("wrench", "a measured wrench was sent but use_measured_wrench is off for this controller").into()
                );
            }
            Some(w) => Some(crate::codec::fixed::<6>("wrench", w, "[fx, fy, fz, mx, my, mz]")?),
            None => None,
        };
        for (k, &i) in self.order.iter().enumerate() {
            self.q[k] = state.position[i];
            self.qd[k] = state.velocity[i];
        }
        // The clock moves only when the step succeeds: on any error the engine and the runtime are
        // exactly as before (`Runtime::step` rolls back), so the next valid state is answered as
        // if this one never came.
        let paused_ns = if resume { self.paused_after_stale(state.stamp_ns) } else { self.clock.paused_ns };
        let first = self.clock.first.unwrap_or(state.stamp_ns);
        // Checked: stamps are the sender's, any i64 may come.
        let elapsed = state.stamp_ns.checked_sub(first).and_then(|d| d.checked_sub(paused_ns)).ok_or_else(|| {
            FieldError::new(
                "stamp_ns",
                format!("{} is too far from the clock's start {first}: the difference overflows 64 bits", state.stamp_ns),
            )
        })?;
        if let Some(last) = self.clock.last {
            let before = last.saturating_sub(first).saturating_sub(self.clock.paused_ns);
            if elapsed.saturating_sub(before) > MAX_CLOCK_STEP_NS {
                return Err(too_far_after(state.stamp_ns, last, MAX_CLOCK_STEP_NS));
            }
        }
        let time = elapsed as f64 * 1e-9;
        let from = self.clock.last.map(|_| self.clock.last_time);
        let out = match self.runtime.step(from, time, &self.q, &self.qd, wrench.as_ref()) {
            Ok(out) => out,
            Err(e) => {
                // A position, velocity or wrench outside its bounds is the payload's fault: name its entry.
                let entry = match &e {
                    RuntimeError::Input { input, .. } => input.split_once('.').and_then(|(what, rest)| {
                        let list = match what {
                            "q" => "position",
                            "qd" => "velocity",
                            "wrench" => {
                                const AXES: [&str; 6] = ["force.x", "force.y", "force.z", "moment.x", "moment.y", "moment.z"];
                                return AXES.iter().position(|a| *a == rest).map(|i| format!("wrench[{i}]"));
                            }
                            _ => return None,
                        };
                        let k = self.joints.iter().position(|j| j == rest)?;
                        Some(format!("{list}[{}]", self.order[k]))
                    }),
                    _ => None,
                };
                return Err(match entry {
                    Some(field) => EngineError::Input(FieldError::new(field, e.to_string())),
                    None => EngineError::Controller(e.to_string()),
                });
            }
        };
        self.clock.first = Some(first);
        self.clock.last = Some(state.stamp_ns);
        self.clock.last_time = time;
        self.clock.paused_ns = paused_ns;
        let c = &mut self.command;
        c.stamp_ns = state.stamp_ns;
        c.seq = state.seq;
        c.outputs.copy_from(out);
        Ok(&self.command)
    }

    /// The watchdog's resume rule: after a stale period the trajectory clock does not count the gap.
    /// The next state is taken as one control period after the last accepted one (the trajectory
    /// continues where it stopped, the virtual joints move over one period), so a robot that held
    /// still during its fallback is not pulled towards where the trajectory would be by now.
    fn paused_after_stale(&self, next_stamp: i64) -> i64 {
        match self.clock.last {
            Some(last) if next_stamp.saturating_sub(last) > self.period_ns => {
                self.clock.paused_ns.saturating_add(next_stamp.saturating_sub(last) - self.period_ns)
            }
            _ => self.clock.paused_ns,
        }
    }

    /// Forgets the clock (the next state's stamp is the new start), the memory, the virtual joints;
    /// keeps the tunables.
    pub fn reset(&mut self) {
        self.runtime.reset();
        self.clock = Clock::default();
        self.reference_stamp = None;
        self.wrench_stamp = None;
    }

    /// A target pose (when `use_external_reference` is on).
    pub fn set_reference(&mut self, msg: &crate::codec::ReferenceMsg) -> Result<(), EngineError> {
        if !self.runtime.options().external_reference {
            return Err(FieldError::new("reference", "use_external_reference is off for this controller").into());
        }
        let (position, quaternion, twist, acceleration) = msg.checked()?;
        if self.reference_stamp.is_some_and(|s| msg.stamp_ns <= s) {
            return Err(FieldError::new("stamp_ns", "not after the last accepted reference").into());
        }
        self.runtime
            .set_reference(&ExternalReference { position, orientation: quaternion, twist, acceleration })
            .map_err(|e| EngineError::Input(FieldError::new("reference", e.to_string())))?;
        self.reference_stamp = Some(msg.stamp_ns);
        Ok(())
    }

    /// A measured wrench (when `use_measured_wrench` is on).
    pub fn set_wrench(&mut self, msg: &crate::codec::WrenchMsg) -> Result<(), EngineError> {
        let nu = msg.checked()?;
        if self.wrench_stamp.is_some_and(|s| msg.stamp_ns <= s) {
            return Err(FieldError::new("stamp_ns", "not after the last accepted wrench").into());
        }
        self.runtime.set_wrench(&nu).map_err(|e| EngineError::Input(FieldError::new("wrench", e.to_string())))?;
        self.wrench_stamp = Some(msg.stamp_ns);
        Ok(())
    }

    /// The live tunables, name -> value.
    pub fn tunables(&self) -> Vec<(String, f64)> {
        self.runtime.tunables().filter(|(name, _)| self.runtime.variables().get(name).is_some_and(|v| self.uses(v.methods))).collect()
    }

    fn uses(&self, methods: &[Method]) -> bool {
        methods.is_empty() || methods.contains(&self.method())
    }

    /// Applies a set of tunable changes atomically: all are checked (known, tunable, used by this
    /// method, finite, within bounds) before any is applied; if the runtime refuses one, the ones
    /// already applied are put back.
    pub fn set_tunables(&mut self, changes: &[(String, f64)]) -> Result<(), FieldError> {
        if changes.is_empty() {
            return Err(FieldError::new("set", "no change given"));
        }
        for (name, value) in changes {
            let field = || format!("set.{name}");
            let var = self.runtime.variables().get(name).ok_or_else(|| FieldError::new(field(), "unknown parameter"))?;
            if var.variability != Variability::Tunable {
                return Err(FieldError::new(field(), "not tunable while running"));
            }
            if !self.uses(var.methods) {
                return Err(FieldError::new(field(), format!("not used by method {}", self.method())));
            }
            if !value.is_finite() {
                return Err(FieldError::new(field(), format!("not finite: {value}")));
            }
            if let Some(min) = var.min.filter(|m| value < m) {
                return Err(FieldError::new(field(), format!("{value} is below the minimum {min}")));
            }
            if let Some(max) = var.max.filter(|m| value > m) {
                return Err(FieldError::new(field(), format!("{value} is above the maximum {max}")));
            }
        }
        let before: Vec<(String, f64)> = changes.iter().filter_map(|(n, _)| self.runtime.tunable(n).map(|v| (n.clone(), v))).collect();
        for (i, (name, value)) in changes.iter().enumerate() {
            if let Err(e) = self.runtime.set_tunable(name, *value) {
                for (n, v) in before[..i].iter().rev() {
                    let _ = self.runtime.set_tunable(n, *v);
                }
                return Err(FieldError::new(format!("set.{name}"), e.to_string()));
            }
        }
        Ok(())
    }
}
