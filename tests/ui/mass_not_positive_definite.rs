// M(q) symmetric and invertible but indefinite at the operating point: not an inertia matrix.
#[mpc::control_affine(
    position = [q1, q2], velocity = [v1, v2], input = [t1, t2],
    mass = [[1.0, 2.0], [2.0, 1.0 + q1.powi(2)]],
    coriolis = [[0.0, 0.0], [0.0, 0.0]],
    gravity = [0.0, 0.0],
    operating_point = [0.0, 0.0, 0.0, 0.0],
)]
pub struct Indefinite;

fn main() {}
