//! Rigid-body dynamics: `tau = M(q) qdd + c(q, qd) + g(q)` (Woolfrey et al., eq. 8 without tau_R).

mod crba;
mod rnea;

pub use crba::crba;
pub use rnea::{coriolis, gravity_torque, rnea, rnea_with_wrench};
