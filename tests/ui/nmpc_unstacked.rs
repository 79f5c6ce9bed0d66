// `#[nonlinear_mpc]` needs the model of a `#[control_affine]` above it.
#[mpc::nonlinear_mpc(sample_time = 0.05, horizon = 10, q = [1.0, 1.0], r = [0.1])]
pub struct Pendulum;

fn main() {}
