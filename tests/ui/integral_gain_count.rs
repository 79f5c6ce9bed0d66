// With `integral = true` the gains are [k_I, k_0, …, k_(r−1)]: three for relative degree 2.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    gains = [6.0, 5.0],
    integral = true,
)]
pub struct Pendulum;

fn main() {}
