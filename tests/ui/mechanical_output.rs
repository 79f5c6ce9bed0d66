// In mechanical form the outputs are the joint positions (the law is (2.158)).
#[mpc::control_affine(
    position = [q], velocity = [v], input = [tau], output = [v],
    mass = [[m]], coriolis = [[0.0]], gravity = [m * 9.81 * q.sin()],
)]
pub struct Link {
    pub m: f64,
}

fn main() {}
