// Poles of −1e200 give the gain k_0 = 1e400, which is not an f64: refused, not emitted as `inf`.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, 0.0], g = [0.0, 1.0], output = [x1],
    poles = [-1e200, -1e200],
)]
pub struct HugePoles;

fn main() {}
