// The controller `TMpc<T>` is generic over `T`: a struct named `T` would be hidden inside it.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]],
    horizon = 5,
)]
pub struct T;

fn main() {}
