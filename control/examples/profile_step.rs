//! Runs many proposed control steps on the Sawyer, for a profiler (`perf record`, callgrind).
use brace_control::controllers::*;
use brace_control::trajectory::TaskReference;
use brace_control::*;
use nalgebra::Vector3;
fn main() {
    let model =
        Model::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap();
    let method: Method = std::env::args().nth(1).unwrap_or("proposed".into()).parse().unwrap();
    let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
    let mut c = make_controller(method, &model, ControllerParams::new(&model, nu)).unwrap();
    let q = [0.1, -0.9, 0.2, 1.9, -0.3, 0.6, 1.0];
    let qd = [0.1; 7];
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &q).unwrap();
    let pose = frame_pose(&model, &data, model.tip);
    let reference = TaskReference::hold(pose.translation, pose.rotation);
    let mut out = ControlOutput::new(7);
    let steps: usize = std::env::args().nth(2).map_or(200_000, |s| s.parse().unwrap());
    let t = std::time::Instant::now();
    for k in 0..steps {
        let input = ControlInput { time: k as f64 * 1e-3, q: &q, qd: &qd, reference: &reference };
        c.step(&model, &input, &mut out).unwrap();
    }
    println!("{:.0} ns per step", t.elapsed().as_nanos() as f64 / steps as f64);
}
