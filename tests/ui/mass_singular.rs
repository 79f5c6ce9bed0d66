// M(q) singular for every q: the joint accelerations are undefined.
#[mpc::control_affine(
    position = [q1, q2], velocity = [v1, v2], input = [t1, t2],
    mass = [[m, m * q2.cos()], [m * q2.cos(), m * q2.cos().powi(2)]],
    coriolis = [[0.0, 0.0], [0.0, 0.0]],
    gravity = [0.0, 0.0],
)]
pub struct Singular {
    pub m: f64,
}

fn main() {}
