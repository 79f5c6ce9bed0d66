// Five inputs, two of them acting through the same column: A(x) is singular for every state.
// Refused as with four inputs (det A is not formed symbolically beyond four).
#[mpc::control_affine(
    state = [x1, x2, x3, x4, x5], input = [u1, u2, u3, u4, u5],
    f = [0.0, 0.0, 0.0, 0.0, 0.0],
    g = [[1.0, 0.0, 0.0, 0.0, 0.0],
         [0.0, 1.0, 0.0, 0.0, 0.0],
         [0.0, 0.0, 1.0, 0.0, 0.0],
         [0.0, 0.0, 0.0, 1.0, 1.0],
         [0.0, 0.0, 0.0, 1.0, 1.0]],
    output = [x1, x2, x3, x4, x5],
)]
pub struct FiveInputs;

fn main() {}
