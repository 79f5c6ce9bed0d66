// The general form (state, f, g) and the mechanical form (mass, …) do not mix.
#[mpc::control_affine(
    state = [q, v], position = [q], velocity = [v], input = [tau],
    mass = [[m]], coriolis = [[0.0]], gravity = [m * 9.81 * q.sin()],
)]
pub struct Link {
    pub m: f64,
}

fn main() {}
