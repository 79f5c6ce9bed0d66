// The build fails when the derived relative degree disagrees with the expected one.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1.sin()], g = [0.0, 1.0], output = [x1],
    expect_relative_degree = 3,
)]
pub struct Pendulum;

fn main() {}
