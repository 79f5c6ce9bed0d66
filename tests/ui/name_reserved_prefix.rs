// A state named like a temporary of the generated code (`__mpc_t0`) is refused: the prefix is
// reserved for emitted names (it used to be shadowed by `let __mpc_t0 = …`, a wrong law).
#[mpc::control_affine(
    state = [x1, __mpc_t0], input = [u],
    f = [__mpc_t0, -(x1.sin() * x1.cos()) - x1.sin() * x1.cos() * __mpc_t0],
    g = [0.0, 1.0],
    output = [x1],
)]
pub struct Shadowed;

fn main() {}
