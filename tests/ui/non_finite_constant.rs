// A constant part that is not a finite number (0/0) is refused, not folded to 0.
#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -x1 + 0.0 / 0.0], g = [0.0, 1.0], output = [x1])]
pub struct ZeroOverZero;

fn main() {}
