// After an error the macro still emits the API, so the code using it sees no cascade.
use mpc::__private::nalgebra::SVector;

#[mpc::control_affine(state = [x1, x2], input = [u], f = [x2], g = [0.0, 1.0], output = [x1])]
pub struct Broken;

fn main() {
    let x = SVector::<f64, 2>::new(0.1, 0.0);
    let v = SVector::<f64, 1>::new(0.0);
    let u = Broken.linearizing_control(&x, &v);
    let _ = (u, Broken::NX, Broken::RELATIVE_DEGREE, Broken.dynamics(&x, &SVector::zeros()));
}
