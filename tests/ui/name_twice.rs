// A state and a parameter cannot share a name.
#[mpc::control_affine(state = [x, l], input = [u], f = [l, -x], g = [0.0, 1.0], output = [x])]
pub struct Clash {
    pub l: f64,
}

fn main() {}
