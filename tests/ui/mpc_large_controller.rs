// A controller above 1 MiB warns at compile time (denied here to see the message); the
// warning points at the horizon and says how to build it in place or silence it.
#![deny(deprecated)]

#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]],
    q = diag(1.0, 1.0), r = [[0.1]], horizon = 300,
    u_min = [-1.0], u_max = [1.0],
)]
pub struct Big;

fn main() {}
