// Every error of one declaration is reported in one build.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2], g = [0.0, 1.0], output = [x1],
    operating_point = [0.0, 0.0, 0.0], horizon = 10,
)]
pub struct Broken;

fn main() {}
