// Two `#[linear_mpc]` on one struct would both emit `PlantMpc`.
#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[0.1]], horizon = 10)]
#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, 1.0), r = [[1.0]], horizon = 20)]
pub struct Plant;

fn main() {
    let _ = PlantMpc::<f64>::new();
}
