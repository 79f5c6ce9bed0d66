// `r#x1` and `x1` are one identifier in Rust: declared twice, the second would shadow the first.
#[mpc::control_affine(
    state = [r#x1, x1], input = [u], f = [x1, -r#x1], g = [0.0, 1.0], output = [r#x1],
)]
pub struct RawTwice;

fn main() {}
