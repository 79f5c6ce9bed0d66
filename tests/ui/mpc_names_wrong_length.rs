// A name list must have one name per state (input, output): refused on the list.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]], horizon = 5,
    state_names = ["position"],
    input_names = ["force", "force"],
)]
pub struct Cart;

fn main() {}
