//! `docs/interface.md`: the variable table of every shipped scenario, generated.

use super::{Runtime, RuntimeError, RuntimeOptions};
use crate::controllers::Method;
use crate::scenario::ControllerSetup;

/// The Markdown reference page of the runtime's variables (`docs/interface.md`), one table per
/// scenario file and the controller setup it resolves to.
pub fn interface_markdown(setups: &[(&str, &ControllerSetup)]) -> Result<String, RuntimeError> {
    use std::fmt::Write as _;
    let mut s = String::from(
        "# Controller interface\n\n\
         Generated from the runtime's declarations (`control/src/runtime/declare/`) by\n\
         `BRACE_WRITE_DOCS=1 cargo test -p brace-control --test runtime interface_page`; a test fails when this\n\
         page is stale. The FMU's `modelDescription.xml`, the service's configuration reply and message layouts\n\
         and the columns of `brace simulate`'s `timeseries.csv` come from the same declarations, with the same\n\
         names: `timeseries.csv` has `t`, then the inputs `q.*` and `qd.*`, then every output below.\n\n\
         - Inputs are the physical joints only; virtual joints (Sec. 6.2) are the controller's own state\n\
           (`q_virtual.*` and `qd_virtual.*` outputs: position and velocity of that state at the step's time,\n\
           the values `brace simulate` records for them).\n\
         - `reference.*` inputs count only when `use_external_reference` is on, `wrench.*` only when\n\
           `use_measured_wrench` is on; `alpha1` stays the scenario's.\n\
         - Tunable parameters may change between steps; each change is checked against its bounds and by the\n\
           controller before it is applied. Fixed ones are set before initialisation.\n\
         - Enumerations are numbered from 1 in the order listed. `status`: 1 ok, 2 safety_active, 3 failed,\n\
           4 task_degraded, 5 observer_limited.\n\
         - Every real input, output and parameter has bounds (`min`, `max`). A parameter's are its range. An\n\
           input's and an output's are plausibility bounds: they refuse garbage and no state a run reaches\n\
           (over every shipped scenario and method the largest values are |q| 9.5 rad, |qd| 3.9 rad/s, 60 N,\n\
           |tau| 80 N m, h 2.2e3; each bound is at least 100 times larger, but for those that hold by construction:\n\
           quaternion components within 1.001, `orientation_error` within 4 rad). An input outside its bounds, or not\n\
           finite, is refused before anything is set, naming it. A step whose output would be non-finite or\n\
           outside its bounds fails with an error naming the output (`output tau.right_j1 = ... is outside its\n\
           plausible range`), gives no torque, and leaves the runtime as it was. A scenario whose start values\n\
           are outside the inputs' bounds is refused when it is loaded. A saved state (snapshot, FMU state) is\n\
           checked against the same bounds, its times within 1e10 s.\n\
         - Value references are the row numbers from 0, in the order below.\n\
         - The service's command message names `tau` `effort` (as ROS's JointState does) and gives the\n\
           Boolean outputs per joint (`saturated`, `rate_limited`) as lists of the joint names that are set.\n",
    );
    s.push_str(RENAMES);
    for (file, setup) in setups {
        let rt = Runtime::new(setup, RuntimeOptions::new(Method::Proposed))?;
        let _ = write!(
            s,
            "\n## `{}` ({file})\n\n{}\n\nPhysical joints: {}. Virtual joints: {}. Start values are the scenario's (method `proposed`).\n\n",
            setup.name,
            setup.description,
            rt.physical_joints().join(", "),
            if rt.virtual_joints().is_empty() { "none".to_string() } else { rt.virtual_joints().join(", ") },
        );
        s.push_str(&rt.variables().markdown());
    }
    Ok(s)
}

/// The names that changed when every shell took the variables' names.
const RENAMES: &str = "\n## Renamed columns and fields\n\n\
One name per quantity: `timeseries.csv` and the service's messages now use the variable names above.\n\n\
| old name | where | name now |\n|---|---|---|\n\
| `q_<joint>`, `qd_<joint>` (physical joints) | timeseries.csv | `q.<joint>`, `qd.<joint>` |\n\
| `q_<joint>`, `qd_<joint>` (virtual joints) | timeseries.csv | `q_virtual.<joint>`, `qd_virtual.<joint>` |\n\
| `tau_<joint>`, `tau_R_<joint>` | timeseries.csv | `tau.<joint>`, `tau_R.<joint>` (physical joints only; virtual joints carry none) |\n\
| `position_error_m` | timeseries.csv | `position_error` |\n\
| `orientation_error_rad` | timeseries.csv | `orientation_error` |\n\
| `sigma_min_lower_bound` | timeseries.csv | `min_singular_value` |\n\
| `limit_blend_time = 0` for the literal rule | FMU, service | `limit_switch = literal` |\n\n\
summary.json keeps its keys (`mean_sum_abs_tau`, `max_position_error_m`, ...).\n";
