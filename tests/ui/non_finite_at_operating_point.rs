// A subexpression that is not finite at the operating point (ln 0) is refused there.
#[mpc::control_affine(
    state = [x1, x2], input = [u], f = [x2, -x1 + x1.ln()], g = [0.0, 1.0], output = [x1],
    operating_point = [0.0, 0.0]
)]
pub struct LogAtZero;

fn main() {}
