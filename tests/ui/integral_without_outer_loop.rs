// Integral action belongs to the outer loop: without `poles` or `gains` there is none.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    integral = true,
)]
pub struct Pendulum;

fn main() {}
