// ẋ1 = a sin x2, ẋ2 = −x1² + u, y = x1: A(x) = a cos x2 vanishes at x2 = π/2, where f64 gives
// cos(π/2) = 6e-17. Refused by the rule the law applies at run time (det A relative to the
// magnitudes of its entries), not only when exactly zero.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [a * x2.sin(), -x1.powi(2)], g = [0.0, 1.0], output = [x1],
    operating_point = [0.0, PI / 2.0],
)]
pub struct SinGain {
    pub a: f64,
}

fn main() {}
