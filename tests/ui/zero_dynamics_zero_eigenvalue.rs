// ẇ = eʷ − 1 − w is unstable at w = 0 although its linearisation has the eigenvalue 0: zero
// dynamics with an eigenvalue on the imaginary axis are refused unless allowed.
#[mpc::control_affine(
    state = [w, x2], input = [u], f = [w.exp() - 1.0 - w, 0.0], g = [0.0, 1.0], output = [x2],
    operating_point = [0.0, 0.0],
)]
pub struct Marginal;

fn main() {}
