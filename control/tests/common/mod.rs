//! Shared test helpers: our robots, random states within limits.
#![allow(dead_code)]

use brace_control::{Data, Model};

pub fn robot_path(file: &str) -> String {
    format!("{}/../robots/{}", env!("CARGO_MANIFEST_DIR"), file)
}

pub fn sawyer() -> Model {
    Model::from_urdf_file(robot_path("sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap()
}

pub fn arm6() -> Model {
    Model::from_urdf_file(robot_path("arm6.urdf"), "base_link", "frame6").unwrap()
}

pub fn arm6_ball() -> Model {
    Model::from_urdf_file(robot_path("arm6-ball.urdf"), "base_link", "virtual_ee").unwrap()
}

pub fn all_models() -> Vec<(&'static str, Model)> {
    vec![("sawyer", sawyer()), ("arm6", arm6()), ("arm6-ball", arm6_ball())]
}

/// A small deterministic generator (splitmix64), so tests need no extra crate for fixed seeds.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
    /// q within limits (continuous joints in +-pi), qd and qdd in +-2.
    pub fn state(&mut self, model: &Model) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let q = model
            .joints
            .iter()
            .map(|j| {
                let lo = j.limits.lower.max(-std::f64::consts::PI);
                let hi = j.limits.upper.min(std::f64::consts::PI);
                self.uniform(lo, hi)
            })
            .collect();
        let qd = (0..model.nv()).map(|_| self.uniform(-2.0, 2.0)).collect();
        let qdd = (0..model.nv()).map(|_| self.uniform(-2.0, 2.0)).collect();
        (q, qd, qdd)
    }
}

pub fn data(model: &Model) -> Data {
    Data::new(model)
}
