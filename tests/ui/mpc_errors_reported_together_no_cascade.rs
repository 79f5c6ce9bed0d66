// Two bad arguments are reported in one build, and the code using the controller adds no
// error of its own (a stub of the API is emitted after the errors).
#[mpc::linear_mpc(a = [[1.0, 0.1], [0.0, 1.0]], b = [[0.005], [0.1]], q = diag(1.0, -1.0), r = [[0.1]], horizon = 10, terminal = ricatti)]
pub struct Plant;

fn main() {
    let mut c = PlantMpc::<f64>::new();
    let s = c.step(&[1.0, 0.0]).unwrap();
    println!("{:?}", s.u);
}
