//! Options shared by every subcommand that loads a robot.

use brace_control::{urdf_root_and_leaves, Model};
use clap::Args;
use nalgebra::Vector3;
use std::path::PathBuf;

/// Which robot, which chain, which gravity.
#[derive(Args, Clone, Debug)]
pub struct RobotArgs {
    /// URDF file of the robot.
    #[arg(long, value_name = "URDF", required_unless_present = "scenario")]
    pub robot: Option<PathBuf>,
    /// Base frame (link name); default: the URDF's root link.
    #[arg(long)]
    pub base: Option<String>,
    /// Tip frame (link name); default: the only leaf link, if there is exactly one.
    #[arg(long)]
    pub tip: Option<String>,
    /// Gravity in base coordinates, m/s^2, as x,y,z.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, default_value = "0,0,-9.81")]
    pub gravity: String,
}

impl RobotArgs {
    /// Loads the model the options describe.
    pub fn load(&self) -> Result<Model, String> {
        let robot = self.robot.as_ref().ok_or("--robot: no URDF file given")?;
        let (root, leaves) = urdf_root_and_leaves(robot).map_err(|e| e.to_string())?;
        let base = self.base.clone().unwrap_or(root);
        let tip = match &self.tip {
            Some(t) => t.clone(),
            None => match leaves.as_slice() {
                [one] => one.clone(),
                _ => {
                    return Err(format!(
                        "{}: several leaf links ({}); choose one with --tip",
                        robot.display(),
                        brace_control::limits::name_list(leaves.iter().map(String::as_str), 20)
                    ))
                }
            },
        };
        let gravity = parse_vector("--gravity", &self.gravity, Some(3))?;
        let model = Model::from_urdf_file(robot, &base, &tip).map_err(|e| e.to_string())?;
        Ok(model.with_gravity(Vector3::new(gravity[0], gravity[1], gravity[2])))
    }
}

/// Parses a comma-separated list of numbers; `expected` checks the count.
pub fn parse_vector(flag: &str, text: &str, expected: Option<usize>) -> Result<Vec<f64>, String> {
    let values = text
        .split(',')
        .map(str::trim)
        .enumerate()
        .map(|(i, s)| {
            s.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| format!("{flag}: entry {} is '{s}', not a finite number", i + 1))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if let Some(n) = expected {
        if values.len() != n {
            return Err(format!("{flag} has {} values, expected {n}", values.len()));
        }
    }
    Ok(values)
}
