//! Loops over one kernel on the Sawyer, for a profiler: `profile_kernels crba|rnea|fk`.
use brace_control::*;
use nalgebra::Vector3;
fn main() {
    let model =
        Model::from_urdf_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap();
    let which = std::env::args().nth(1).unwrap_or("crba".into());
    let states = model.spread_configurations(16);
    let mut data = Data::new(&model);
    let n = 2_000_000;
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    for k in 0..n {
        let q = std::hint::black_box(&states[k % 16]);
        match which.as_str() {
            "rnea" => acc += rnea(&model, &mut data, q, q, q).unwrap()[0],
            "fk" => {
                forward_kinematics(&model, &mut data, q).unwrap();
                acc += frame_jacobian(&model, &mut data, model.tip, &Vector3::zeros())[(0, 0)];
            }
            _ => acc += crba(&model, &mut data, q).unwrap()[(0, 0)],
        }
    }
    println!("{which}: {:.1} ns per call ({acc:.3})", t.elapsed().as_nanos() as f64 / n as f64);
}
