//! `brace inspect`: a model and its kinematics and dynamics at one or more states.

use crate::robot_args::{parse_vector, RobotArgs};
use brace_control::*;
use clap::Args;
use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Arguments of `brace inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    #[command(flatten)]
    robot: RobotArgs,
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
        eprintln!(
            "warning: {label}: joint {} = {} is outside its limits [{}, {}] by {:+.6}",
            j.name, q[i], j.limits.lower, j.limits.upper, amount
        );
    }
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

/// Runs `brace inspect`.
pub fn run(args: &InspectArgs) -> Result<(), String> {
    let model = args.robot.load()?;
    for w in &model.warnings {
        eprintln!("warning: {w}");
    }
    let mut data = Data::new(&model);
    let n = model.nv();
    if let Some(path) = &args.states {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let states: Vec<StateIn> = serde_json::from_str(&text).map_err(|e| {
            format!("{}: expected a JSON list of {{\"q\": [...], \"qd\": [...], \"qdd\": [...]}}: {e}", path.display())
        })?;
        let mut out = Vec::with_capacity(states.len());
        for (i, s) in states.into_iter().enumerate() {
            let label = format!("{} state {i}", path.display());
            check_length(&model, &format!("{label}: q"), &s.q)?;
            let qd = s.qd.unwrap_or_else(|| vec![0.0; n]);
            check_length(&model, &format!("{label}: qd"), &qd)?;
            if let Some(qdd) = &s.qdd {
                check_length(&model, &format!("{label}: qdd"), qdd)?;
            }
            warn_limits(&model, &label, &s.q);
            out.push(evaluate(&model, &mut data, s.q, qd, s.qdd).map_err(|e| format!("{label}: {e}"))?);
        }
        if args.json {
            println!("{}", serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?);
        } else {
            print_model(&model, &args.robot.robot);
            for (i, s) in out.iter().enumerate() {
                println!("\nstate {i}");
                print_state(&model, s);
            }
        }
        return Ok(());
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
    if args.json {
        println!("{}", serde_json::to_string_pretty(&state).map_err(|e| e.to_string())?);
    } else {
        print_model(&model, &args.robot.robot);
        println!();
        print_state(&model, &state);
    }
    Ok(())
}

fn print_model(model: &Model, path: &std::path::Path) {
    println!(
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
    println!(
        "{:>2}  {:<16} {:<10} {:>10} {:>10} {:>9} {:>9} {:>8} {:>9}",
        "#", "joint", "type", "lower", "upper", "vel", "effort", "damping", "mass kg"
    );
    for (i, j) in model.joints.iter().enumerate() {
        let kind = match (j.kind, j.is_virtual) {
            (_, true) => "virtual",
            (JointKind::Revolute, _) => "revolute",
            (JointKind::Prismatic, _) => "prismatic",
        };
        println!(
            "{:>2}  {:<16} {:<10} {:>10.4} {:>10.4} {:>9.3} {:>9.2} {:>8.2} {:>9.4}",
            i, j.name, kind, j.limits.lower, j.limits.upper, j.limits.velocity, j.limits.effort, j.damping,
            model.inertias[i].mass
        );
    }
    if !model.locked_joints.is_empty() {
        println!("locked (off the chain): {}", model.locked_joints.join(", "));
    }
}

fn fmt(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:.5}")).collect();
    format!("[{}]", items.join(", "))
}

fn print_state(model: &Model, s: &StateOut) {
    println!("q        = {}", fmt(&s.q));
    println!("qd       = {}", fmt(&s.qd));
    let p = [s.fk[0][3], s.fk[1][3], s.fk[2][3]];
    let r = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_fn(|i, j| s.fk[i][j]));
    let (roll, pitch, yaw) = r.euler_angles();
    println!(
        "tip {:<12} position ({:.5}, {:.5}, {:.5}) m, rpy ({:.5}, {:.5}, {:.5}) rad",
        model.frame(model.tip).name, p[0], p[1], p[2], roll, pitch, yaw
    );
    println!("gravity  = {} (N m)", fmt(&s.gravity));
    println!("coriolis = {} (N m)", fmt(&s.coriolis));
    if let Some(t) = &s.rnea {
        println!("rnea     = {} (N m)", fmt(t));
    }
    let diag: Vec<f64> = (0..s.mass_matrix.len()).map(|i| s.mass_matrix[i][i]).collect();
    println!("diag M   = {} (kg m^2)", fmt(&diag));
}
