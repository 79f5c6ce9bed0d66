// `self` is a keyword: it cannot name a state.
#[mpc::control_affine(
    state = [x1, self], input = [u], f = [self, -x1], g = [0.0, 1.0], output = [x1],
)]
pub struct Keyword;

fn main() {}
