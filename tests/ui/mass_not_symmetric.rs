// An inertia matrix is symmetric.
#[mpc::control_affine(
    position = [q1, q2], velocity = [v1, v2], input = [t1, t2],
    mass = [[2.0, 0.5 * q2.cos()], [0.0, 1.0]],
    coriolis = [[0.0, 0.0], [0.0, 0.0]],
    gravity = [0.0, 0.0],
)]
pub struct Skew;

fn main() {}
