//! `brace inspect`: a model and its kinematics and dynamics at one or more states.

use crate::outln;
use crate::output::{self, Failure, Stdout};
use crate::robot_args::{parse_vector, RobotArgs};
use brace_control::*;
use clap::Args;
use nalgebra::{DMatrix, Vector3};
use serde::de::{Error as _, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Arguments of `brace inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// A scenario instead of --robot/--base/--tip: its controller's model (robot, base, task
    /// frame as the tip) with the scenario's `[actuators]` applied, so the mass matrix holds the
    /// armature and `rnea` the armature's torque, as the controller computes them.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["robot", "base", "tip"])]
    scenario: Option<PathBuf>,
    /// Joint positions (rad or m), comma-separated; default all zero.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "states")]
    q: Option<String>,
    /// Joint velocities (rad/s or m/s); default all zero.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "states")]
    qd: Option<String>,
    /// Joint accelerations; when given, the output includes inverse dynamics (`rnea`).
    #[arg(long, allow_hyphen_values = true, conflicts_with = "states")]
    qdd: Option<String>,
    /// JSON file with a list of {"q": [...], "qd": [...], "qdd": [...]} (qd, qdd optional).
    #[arg(long, value_name = "FILE")]
    states: Option<PathBuf>,
    /// Print JSON instead of a readable summary.
    #[arg(long)]
    json: bool,
}

/// One state as read from `--states`.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct StateIn {
    q: Vec<f64>,
    #[serde(default)]
    qd: Option<Vec<f64>>,
    #[serde(default)]
    qdd: Option<Vec<f64>>,
}

/// Everything `inspect` prints for one state. Matrices are row-major nested lists.
#[derive(Serialize, Debug)]
struct StateOut {
    q: Vec<f64>,
    qd: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    qdd: Option<Vec<f64>>,
    /// 4x4 pose of the tip in the base frame.
    fk: Vec<Vec<f64>>,
    /// 6 x n geometric Jacobian of the tip origin, rows [linear; angular], base axes.
    jacobian: Vec<Vec<f64>>,
    /// Jdot qd of the tip origin, [linear; angular].
    jdot_qd: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    /// c(q, qd) without gravity.
    coriolis: Vec<f64>,
    gravity: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rnea: Option<Vec<f64>>,
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn check_length(model: &Model, what: &str, values: &[f64]) -> Result<(), String> {
    if values.len() != model.nv() {
        return Err(format!(
            "{what} has {} values, but the chain has {} joints ({})",
            values.len(),
            model.nv(),
            model.joint_names().join(", ")
        ));
    }
    Ok(())
}

fn warn_limits(model: &Model, label: &str, q: &[f64]) {
    for (i, amount) in model.limit_excursions(q) {
        let j = &model.joints[i];
        output::warn(&format!(
            "{label}: joint {} = {} is outside its limits [{}, {}] by {:+.6}",
            j.name, q[i], j.limits.lower, j.limits.upper, amount
        ));
    }
}

/// Refuses a computed NaN or infinity: it is never printed as a result.
fn check_finite(name: &str, values: impl IntoIterator<Item = f64>) -> Result<(), String> {
    match values.into_iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(format!("computed {name}[{i}] is {v}, not a finite number: the inputs are too large for double precision")),
        None => Ok(()),
    }
}

impl StateOut {
    fn check_finite(&self) -> Result<(), String> {
        check_finite("fk", self.fk.iter().flatten().copied())?;
        check_finite("jacobian", self.jacobian.iter().flatten().copied())?;
        check_finite("jdot_qd", self.jdot_qd.iter().copied())?;
        check_finite("mass_matrix", self.mass_matrix.iter().flatten().copied())?;
        check_finite("coriolis", self.coriolis.iter().copied())?;
        check_finite("gravity", self.gravity.iter().copied())?;
        if let Some(r) = &self.rnea {
            check_finite("rnea", r.iter().copied())?;
        }
        Ok(())
    }
}

/// Calls `f` on each entry of the JSON list in `path` as it is read: memory stays that of one
/// state however long the list. At most `limits::MAX_STATE_LIST_BYTES` are read.
fn for_each_state(path: &Path, mut f: impl FnMut(usize, StateIn) -> Result<(), Failure>) -> Result<usize, Failure> {
    let cannot = |e: std::io::Error| format!("{}: cannot read: {e}", path.display());
    let file = limits::open_regular(path).map_err(cannot)?;
    let limit = limits::MAX_STATE_LIST_BYTES;
    if file.metadata().map_err(cannot)?.len() > limit {
        return Err(format!("{}: is larger than the limit of {limit} bytes (limits::MAX_STATE_LIST_BYTES)", path.display()).into());
    }
    struct Each<'a, F> {
        f: &'a mut F,
        stopped: &'a mut Option<Failure>,
    }
    impl<'de, F: FnMut(usize, StateIn) -> Result<(), Failure>> Visitor<'de> for Each<'_, F> {
        type Value = usize;
        fn expecting(&self, formatter: &mut std::fmt::Formatter) -> std::fmt::Result {
            formatter.write_str("a list of states")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<usize, A::Error> {
            let mut count = 0;
            while let Some(state) = seq.next_element::<StateIn>()? {
                if let Err(e) = (self.f)(count, state) {
                    *self.stopped = Some(e);
                    return Err(A::Error::custom("stopped"));
                }
                count += 1;
            }
            Ok(count)
        }
    }
    let mut stopped = None;
    let reader = std::io::BufReader::new(file.take(limit + 1));
    let mut de = serde_json::Deserializer::from_reader(reader);
    let result = de.deserialize_seq(Each { f: &mut f, stopped: &mut stopped }).and_then(|n| de.end().map(|()| n));
    if let Some(failure) = stopped {
        return Err(failure);
    }
    result.map_err(|e| {
        Failure::Message(format!("{}: expected a JSON list of {{\"q\": [...], \"qd\": [...], \"qdd\": [...]}}: {e}", path.display()))
    })
}

fn evaluate(model: &Model, data: &mut Data, q: Vec<f64>, qd: Vec<f64>, qdd: Option<Vec<f64>>) -> Result<StateOut, String> {
    let e = |err: ModelError| err.to_string();
    forward_velocities(model, data, &q, &qd).map_err(e)?;
    let pose = frame_pose(model, data, model.tip);
    let mut fk = vec![vec![0.0; 4]; 4];
    for r in 0..3 {
        for c in 0..3 {
            fk[r][c] = pose.rotation[(r, c)];
        }
        fk[r][3] = pose.translation[r];
    }
    fk[3][3] = 1.0;
    let jacobian = frame_jacobian(model, data, model.tip, &Vector3::zeros());
    let jacobian = jacobian.row_iter().map(|r| r.iter().copied().collect()).collect();
    let jdot_qd = frame_jdot_qd(model, data, model.tip, &Vector3::zeros()).iter().copied().collect();
    let mass_matrix = rows(crba(model, data, &q).map_err(e)?);
    let coriolis = coriolis(model, data, &q, &qd).map_err(e)?.iter().copied().collect();
    let gravity = gravity_torque(model, data, &q).map_err(e)?.iter().copied().collect();
    let rnea = match &qdd {
        Some(qdd) => Some(rnea(model, data, &q, &qd, qdd).map_err(e)?.iter().copied().collect()),
        None => None,
    };
    Ok(StateOut { q, qd, qdd, fk, jacobian, jdot_qd, mass_matrix, coriolis, gravity, rnea })
}

/// One state of `--states`, checked and evaluated (warnings printed when `warn` is set).
fn state_from_file(model: &Model, data: &mut Data, path: &Path, i: usize, s: StateIn, warn: bool) -> Result<StateOut, String> {
    let label = format!("{} state {i}", path.display());
    check_length(model, &format!("{label}: q"), &s.q)?;
    let qd = s.qd.unwrap_or_else(|| vec![0.0; model.nv()]);
    check_length(model, &format!("{label}: qd"), &qd)?;
    if let Some(qdd) = &s.qdd {
        check_length(model, &format!("{label}: qdd"), qdd)?;
    }
    if warn {
        warn_limits(model, &label, &s.q);
    }
    let out = evaluate(model, data, s.q, qd, s.qdd).map_err(|e| format!("{label}: {e}"))?;
    out.check_finite().map_err(|e| format!("{label}: {e}"))?;
    Ok(out)
}

fn json_of<T: Serialize>(value: &T) -> Result<String, String> {
    serde_json::to_string_pretty(value).map_err(|e| e.to_string())
}

/// Runs `brace inspect`.
pub fn run(args: &InspectArgs) -> Result<(), Failure> {
    let (model, source) = match &args.scenario {
        Some(file) => {
            let scenario = brace_control::scenario::Scenario::load(file).map_err(|e| e.to_string())?;
            let gravity = parse_vector("--gravity", &args.robot.gravity, Some(3))?;
            (scenario.model.with_gravity(Vector3::new(gravity[0], gravity[1], gravity[2])), file.clone())
        }
        None => (args.robot.load()?, args.robot.robot.clone().unwrap_or_default()),
    };
    for w in &model.warnings {
        output::warn(w);
    }
    let mut data = Data::new(&model);
    let n = model.nv();
    if let Some(path) = &args.states {
        // Two passes over the file, one state in memory at a time: the first checks and
        // evaluates every state (nothing is printed if one is bad), the second prints.
        for_each_state(path, |i, s| state_from_file(&model, &mut data, path, i, s, true).map(|_| ()).map_err(Failure::from))?;
        let mut out = Stdout::new();
        if args.json {
            out.put("[")?;
            let count = for_each_state(path, |i, s| {
                let state = state_from_file(&model, &mut data, path, i, s, false)?;
                let json = json_of(&state)?;
                let mut text = String::with_capacity(json.len() + json.len() / 8);
                text.push_str(if i == 0 { "\n" } else { ",\n" });
                for (k, line) in json.lines().enumerate() {
                    if k > 0 {
                        text.push('\n');
                    }
                    text.push_str("  ");
                    text.push_str(line);
                }
                out.put(&text)
            })?;
            out.put(if count == 0 { "]\n" } else { "\n]\n" })?;
        } else {
            out.put(&model_text(&model, &source))?;
            for_each_state(path, |i, s| {
                let state = state_from_file(&model, &mut data, path, i, s, false)?;
                out.put(&format!("\nstate {i}\n{}", state_text(&model, &state)))
            })?;
        }
        return out.finish();
    }
    let parse = |flag: &str, text: &Option<String>| -> Result<Option<Vec<f64>>, String> {
        match text {
            Some(t) => {
                let v = parse_vector(flag, t, None)?;
                check_length(&model, flag, &v)?;
                Ok(Some(v))
            }
            None => Ok(None),
        }
    };
    let q = parse("--q", &args.q)?.unwrap_or_else(|| vec![0.0; n]);
    let qd = parse("--qd", &args.qd)?.unwrap_or_else(|| vec![0.0; n]);
    let qdd = parse("--qdd", &args.qdd)?;
    warn_limits(&model, "--q", &q);
    let state = evaluate(&model, &mut data, q, qd, qdd)?;
    state.check_finite()?;
    if args.json {
        output::print(&format!("{}\n", json_of(&state)?))
    } else {
        output::print(&format!("{}\n{}", model_text(&model, &source), state_text(&model, &state)))
    }
}

fn model_text(model: &Model, path: &std::path::Path) -> String {
    let mut out = String::new();
    outln!(
        out,
        "robot '{}' ({}): base {}, tip {}, {} joints, moving mass {:.4} kg, gravity ({}, {}, {}) m/s^2",
        model.name,
        path.display(),
        model.frame(model.base).name,
        model.frame(model.tip).name,
        model.nv(),
        model.total_mass(),
        model.gravity.x,
        model.gravity.y,
        model.gravity.z
    );
    outln!(
        out,
        "{:>2}  {:<16} {:<10} {:>10} {:>10} {:>9} {:>9} {:>8} {:>8} {:>8} {:>9}",
        "#",
        "joint",
        "type",
        "lower",
        "upper",
        "vel",
        "effort",
        "damping",
        "friction",
        "armature",
        "mass kg"
    );
    for (i, j) in model.joints.iter().enumerate() {
        let kind = match (j.kind, j.is_virtual) {
            (_, true) => "virtual",
            (JointKind::Revolute, _) => "revolute",
            (JointKind::Prismatic, _) => "prismatic",
        };
        outln!(
            out,
            "{:>2}  {:<16} {:<10} {:>10.4} {:>10.4} {:>9.3} {:>9.2} {:>8.2} {:>8.2} {:>8.3} {:>9.4}",
            i,
            j.name,
            kind,
            j.limits.lower,
            j.limits.upper,
            j.limits.velocity,
            j.limits.effort,
            j.damping,
            j.friction,
            j.armature,
            model.inertias[i].mass
        );
    }
    if !model.locked_joints.is_empty() {
        outln!(out, "locked (off the chain): {}", model.locked_joints.join(", "));
    }
    out
}

fn fmt(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.5}")).collect();
    format!("[{}]", items.join(", "))
}

fn state_text(model: &Model, s: &StateOut) -> String {
    let mut out = String::new();
    outln!(out, "q        = {}", fmt(&s.q));
    outln!(out, "qd       = {}", fmt(&s.qd));
    let p = [s.fk[0][3], s.fk[1][3], s.fk[2][3]];
    let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_fn(|i, j| s.fk[i][j]));
    let (roll, pitch, yaw) = r.euler_angles();
    outln!(
        out,
        "tip {:<12} position ({:.5}, {:.5}, {:.5}) m, rpy ({:.5}, {:.5}, {:.5}) rad",
        model.frame(model.tip).name,
        p[0],
        p[1],
        p[2],
        roll,
        pitch,
        yaw
    );
    outln!(out, "gravity  = {} (N m)", fmt(&s.gravity));
    outln!(out, "coriolis = {} (N m)", fmt(&s.coriolis));
    if let Some(t) = &s.rnea {
        outln!(out, "rnea     = {} (N m)", fmt(t));
    }
    let diag: Vec<f64> = (0..s.mass_matrix.len()).map(|i| s.mass_matrix[i][i]).collect();
    outln!(out, "diag M   = {} (kg m^2)", fmt(&diag));
    out
}
