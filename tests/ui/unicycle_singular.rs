// The unicycle with outputs (px, py): the decoupling matrix is singular for every state.
#[mpc::control_affine(
    state = [px, py, th], input = [v, w],
    f = [0.0, 0.0, 0.0],
    g = [[th.cos(), 0.0], [th.sin(), 0.0], [0.0, 1.0]],
    output = [px, py],
)]
pub struct Unicycle;

fn main() {}
