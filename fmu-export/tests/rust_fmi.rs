//! A second importer, written by others: the `fmi` crate (rust-fmi) unzips the packed FMI 2.0 and
//! FMI 3.0 FMUs, parses their modelDescription.xml, loads their binary and steps them closed loop
//! on the built-in plant. The torques equal `brace simulate`'s bit for bit, every control step,
//! for two scenarios (one with virtual joints) and every method; the value references come from
//! rust-fmi's own reading of each model description.

mod common;

use brace_control::controllers::Method;
use brace_control::plant::Plant;
use brace_control::simulation::{simulate_with, Record};
use brace_fmu_package::{stage, write_unpacked};
use common::{library_path, scenario_path};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;
use nalgebra::DVector;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The scenarios: the Sawyer (no virtual joints) and the blasting arm with its virtual joints.
const CASES: [(&str, f64); 2] = [("heavy-lift", 0.2), ("blasting-b", 0.2)];

/// `brace fmu`'s layout (the staged files and `binaries/<platform>/<id>.so`) zipped into `dir`,
/// FMI 2.0 or (`fmi3`) FMI 3.0.
fn packed(scenario: &str, method: Method, fmi3: bool, dir: &Path) -> (PathBuf, brace_fmu_package::FmuContents) {
    let contents = stage(&scenario_path(scenario), method).unwrap();
    let tree = dir.join("tree");
    write_unpacked(&contents, &tree).unwrap();
    if fmi3 {
        std::fs::write(tree.join("modelDescription.xml"), &contents.model_description_3).unwrap();
    }
    let binaries = tree.join(if fmi3 { "binaries/x86_64-linux" } else { "binaries/linux64" });
    std::fs::create_dir_all(&binaries).unwrap();
    std::fs::copy(library_path(), binaries.join(format!("{}.so", contents.model_identifier))).unwrap();
    let fmu = dir.join(format!("{}.fmu", contents.model_identifier));
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&fmu).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    let mut stack = vec![tree.clone()];
    while let Some(folder) = stack.pop() {
        for entry in std::fs::read_dir(&folder).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let name = path.strip_prefix(&tree).unwrap().to_str().unwrap().to_string();
                zip.start_file(name, options).unwrap();
                zip.write_all(&std::fs::read(&path).unwrap()).unwrap();
            }
        }
    }
    zip.finish().unwrap();
    (fmu, contents)
}

/// `brace simulate`'s every control step.
fn every_row(s: &brace_control::scenario::Scenario, method: Method) -> Vec<Record> {
    let mut records = Vec::new();
    simulate_with(
        s,
        method,
        |_| {},
        |r: &Record| {
            records.push(r.clone());
            Ok::<(), std::convert::Infallible>(())
        },
    )
    .unwrap();
    records
}

#[test]
fn rust_fmi_steps_the_fmi2_fmu_as_brace_simulate_does() {
    for (name, duration) in CASES {
        for method in Method::ALL {
            let dir = brace_testkit::TempDir::new("rust-fmi");
            let (fmu, contents) = packed(name, method, false, dir.path());
            let import: Fmi2Import = fmi::import::from_path(&fmu).unwrap();
            let description = import.model_description();
            assert_eq!(description.fmi_version, "2.0");
            assert_eq!(description.guid, contents.guid);
            let vr = |variable: &str| {
                description
                    .model_variables
                    .variables
                    .iter()
                    .find(|v| v.name == variable)
                    .unwrap_or_else(|| panic!("rust-fmi reads no variable {variable}"))
                    .value_reference
            };
            let mut s = contents.scenario.clone();
            s.duration = duration;
            s.record_rate = s.control_rate;
            let physical: Vec<usize> = (0..s.model.nv()).filter(|&i| !s.model.joints[i].is_virtual).collect();
            let names: Vec<&str> = physical.iter().map(|&i| s.model.joints[i].name.as_str()).collect();
            let mut inputs: Vec<u32> = names.iter().map(|j| vr(&format!("q.{j}"))).collect();
            inputs.extend(names.iter().map(|j| vr(&format!("qd.{j}"))));
            let outputs: Vec<u32> = names.iter().map(|j| vr(&format!("tau.{j}"))).collect();

            let mut inst = import.instantiate_cs("rust-fmi", false, true).unwrap();
            inst.setup_experiment(None, 0.0, None).unwrap();
            inst.enter_initialization_mode().unwrap();
            inst.exit_initialization_mode().unwrap();
            let records = every_row(&s, method);
            let n = s.model.nv();
            let mut plant = Plant::new(&s.plant_model, &s.q0, &vec![0.0; n], s.plant_wrench, s.integrator, s.plant_rate)
                .unwrap()
                .with_actuation(s.plant_actuation)
                .unwrap();
            let dt = 1.0 / s.control_rate;
            let mut tau = DVector::zeros(n);
            let mut out = vec![0.0; outputs.len()];
            for (k, record) in records.iter().enumerate() {
                let mut x: Vec<f64> = physical.iter().map(|&i| plant.q[i]).collect();
                x.extend(physical.iter().map(|&i| plant.qd[i]));
                inst.set_real(&inputs, &x).unwrap();
                inst.get_real(&outputs, &mut out).unwrap();
                for (j, &i) in physical.iter().enumerate() {
                    assert_eq!(
                        out[j].to_bits(),
                        record.outputs.tau[j].to_bits(),
                        "{name} {method} step {k} {}: rust-fmi {} simulate {}",
                        names[j],
                        out[j],
                        record.outputs.tau[j]
                    );
                    tau[i] = out[j];
                }
                plant.advance(&s.plant_model, &tau, dt).unwrap();
                inst.do_step(k as f64 * dt, dt, true).unwrap();
            }
            assert_eq!(records.len(), (duration * s.control_rate).round() as usize);
            inst.terminate().unwrap();
        }
    }
}

#[test]
fn rust_fmi_steps_the_fmi3_fmu_as_brace_simulate_does() {
    use fmi::fmi3::import::Fmi3Import;
    use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _};
    use fmi::traits::FmiImport as _;
    for (name, duration) in CASES {
        for method in Method::ALL {
            let dir = brace_testkit::TempDir::new("rust-fmi3");
            let (fmu, contents) = packed(name, method, true, dir.path());
            let import: Fmi3Import = fmi::import::from_path(&fmu).unwrap();
            let description = import.model_description();
            assert_eq!(description.fmi_version, "3.0");
            assert_eq!(description.instantiation_token, contents.instantiation_token);
            let vr = |variable: &str| {
                description
                    .model_variables
                    .find_by_name(variable)
                    .unwrap_or_else(|| panic!("rust-fmi reads no variable {variable}"))
                    .value_reference()
            };
            let (q, qd, tau) = (vr("q"), vr("qd"), vr("tau"));
            let mut s = contents.scenario.clone();
            s.duration = duration;
            s.record_rate = s.control_rate;
            let physical: Vec<usize> = (0..s.model.nv()).filter(|&i| !s.model.joints[i].is_virtual).collect();
            let mut inst = import.instantiate_cs("rust-fmi3", false, true, false, false, &[]).unwrap();
            inst.enter_initialization_mode(None, 0.0, None).unwrap();
            inst.exit_initialization_mode().unwrap();
            let records = every_row(&s, method);
            let n = s.model.nv();
            let mut plant = Plant::new(&s.plant_model, &s.q0, &vec![0.0; n], s.plant_wrench, s.integrator, s.plant_rate)
                .unwrap()
                .with_actuation(s.plant_actuation)
                .unwrap();
            let dt = 1.0 / s.control_rate;
            let mut torque = DVector::zeros(n);
            let mut out = vec![0.0_f64; physical.len()];
            for (k, record) in records.iter().enumerate() {
                let mut x: Vec<f64> = physical.iter().map(|&i| plant.q[i]).collect();
                x.extend(physical.iter().map(|&i| plant.qd[i]));
                inst.set_float64(&[q, qd], &x).unwrap();
                inst.get_float64(&[tau], &mut out).unwrap();
                for (j, &i) in physical.iter().enumerate() {
                    assert_eq!(
                        out[j].to_bits(),
                        record.outputs.tau[j].to_bits(),
                        "{name} {method} step {k} joint {j}: rust-fmi {} simulate {}",
                        out[j],
                        record.outputs.tau[j]
                    );
                    torque[i] = out[j];
                }
                plant.advance(&s.plant_model, &torque, dt).unwrap();
                let (mut event, mut terminate, mut early, mut last) = (true, true, true, f64::NAN);
                inst.do_step(k as f64 * dt, dt, true, &mut event, &mut terminate, &mut early, &mut last).unwrap();
                assert!(!event && !terminate && !early, "{name} {method} step {k}: the out-arguments");
                assert_eq!(last, (k + 1) as f64 * dt, "{name} {method} step {k}: lastSuccessfulTime");
            }
            inst.terminate().unwrap();
        }
    }
}
