// `derivatives = symbolic` keeps the symbolic budget (the degree-10 chain builds with the default,
// Taylor mode); an unknown mode names the accepted ones.
#[mpc::control_affine(
    state = [x1, x2, x3, x4, x5, x6, x7, x8, x9, x10], input = [u],
    f = [x2 + 0.1 * (x1.sin() * 0.0.exp()).tanh(), x3 + 0.1 * (x2.sin() * x1.exp()).tanh(), x4 + 0.1 * (x3.sin() * x2.exp()).tanh(), x5 + 0.1 * (x4.sin() * x3.exp()).tanh(), x6 + 0.1 * (x5.sin() * x4.exp()).tanh(), x7 + 0.1 * (x6.sin() * x5.exp()).tanh(), x8 + 0.1 * (x7.sin() * x6.exp()).tanh(), x9 + 0.1 * (x8.sin() * x7.exp()).tanh(), x10 + 0.1 * (x9.sin() * x8.exp()).tanh(), 0.1 * (x10.sin() * x9.exp()).tanh()],
    g = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    output = [x1],
    derivatives = symbolic
)]
pub struct DeepChainSymbolic;

#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2, -x1], g = [0.0, 1.0], output = [x1], derivatives = taylr)]
pub struct Typo;

fn main() {}
