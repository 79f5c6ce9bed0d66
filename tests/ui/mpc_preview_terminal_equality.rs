// A reference preview moves every stage's reference; the terminal equality holds one.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.0], [0.1]],
    q = diag(1.0, 1.0), r = [[1.0]], horizon = 10, terminal = equality,
    preview = true,
)]
pub struct Plant;

fn main() {}
