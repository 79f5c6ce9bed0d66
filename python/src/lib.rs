//! Python bindings for controllers declared with `mpc`, by PyO3: a template to copy.
//!
//! A controller's declaration stays in Rust (it is compiled by the macros inside `cargo build`);
//! the wrapper below exposes its `step` / law to Python, converting errors and statuses into
//! Python values. Build and test with `python/run_test.sh` (it runs `python/test_mpc.py`).
//!
//! The step itself does no heap allocation; the Python glue allocates the returned lists.

use mpc::controller::MpcStatus;
use pyo3::exceptions::{PyArithmeticError, PyValueError};
use pyo3::prelude::*;

/// The double integrator x(k+1) = [[1, 0.1], [0, 1]] x(k) + [0.005, 0.1] u(k), |u| ≤ 1, N = 50.
#[mpc::linear_mpc(
    a = [[1.0, 0.1], [0.0, 1.0]],
    b = [[0.005], [0.1]],
    q = diag(1.0, 1.0),
    r = [[0.1]],
    p = diag(1.0, 1.0),
    horizon = 50,
    u_min = [-1.0],
    u_max = [1.0],
)]
pub struct DoubleIntegrator;

/// The pendulum (2.150): ẋ1 = x2, ẋ2 = −(g/l) sin x1 + u/(m l²), y = x1.
#[mpc::control_affine(
    state = [x1, x2], input = [u],
    f = [x2, -(g / l) * x1.sin()],
    g = [0.0, 1.0 / (m * l.powi(2))],
    output = [x1],
    operating_point = [0.0, 0.0],
    poles = [-2.0, -3.0],
)]
pub struct Pendulum {
    pub m: f64,
    pub l: f64,
    pub g: f64,
}

fn status_name(s: MpcStatus) -> String {
    format!("{s:?}")
}

/// `DoubleIntegratorMpc()` — `step(x) -> (u, status, iterations)`; `u_seq()` the planned U.
#[pyclass(name = "DoubleIntegratorMpc")]
struct PyDoubleIntegratorMpc {
    inner: DoubleIntegratorMpc,
}

#[pymethods]
impl PyDoubleIntegratorMpc {
    #[new]
    fn new() -> Self {
        Self {
            inner: DoubleIntegratorMpc::new(),
        }
    }

    /// One receding-horizon step from the measured state `x` (2 floats). Raises `ValueError`
    /// for a non-finite state; the status says whether the QP was solved.
    fn step(&mut self, x: [f64; 2]) -> PyResult<(Vec<f64>, String, u32)> {
        let s = self
            .inner
            .step(&x)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((s.u.to_vec(), status_name(s.status), s.iterations))
    }

    /// New input bounds `lo ≤ u ≤ hi` from the next step on (`float("inf")` lifts one).
    /// Raises `ValueError` (and changes nothing) for NaN, `lo > hi`, or a bound not declared.
    fn set_input_bounds(&mut self, lo: [f64; 1], hi: [f64; 1]) -> PyResult<()> {
        self.inner
            .set_input_bounds(&lo, &hi)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// The input sequence U of the last step.
    fn u_seq(&self) -> Vec<f64> {
        self.inner.u_seq().to_vec()
    }

    /// Sizes: (NX, NU, HORIZON).
    #[staticmethod]
    fn sizes() -> (usize, usize, usize) {
        (
            DoubleIntegrator::NX,
            DoubleIntegrator::NU,
            DoubleIntegrator::HORIZON,
        )
    }
}

/// `Pendulum(m, l, g)` — `control(x, theta_ref) -> u` by the linearising law and outer loop.
#[pyclass(name = "Pendulum")]
struct PyPendulum {
    inner: Pendulum,
}

#[pymethods]
impl PyPendulum {
    #[new]
    fn new(m: f64, l: f64, g: f64) -> Self {
        Self {
            inner: Pendulum { m, l, g },
        }
    }

    /// u = A(x)⁻¹(v − b(x)) with v from the outer loop towards a constant θ_ref. Raises
    /// `ArithmeticError` where the law is undefined (singular decoupling, non-finite data).
    fn control(&self, x: [f64; 2], theta_ref: f64) -> PyResult<f64> {
        let x = mpc::SVector::<f64, 2>::from(x);
        let r = Pendulum::constant_reference(&mpc::SVector::<f64, 1>::new(
            theta_ref,
        ));
        self.inner
            .control(&x, &r)
            .map(|u| u[0])
            .map_err(|e| PyArithmeticError::new_err(e.to_string()))
    }

    /// ẋ = f(x) + g(x)u, for simulating the plant from Python.
    fn dynamics(&self, x: [f64; 2], u: f64) -> [f64; 2] {
        let x = mpc::SVector::<f64, 2>::from(x);
        let u = mpc::SVector::<f64, 1>::new(u);
        let d = self.inner.dynamics(&x, &u);
        [d[0], d[1]]
    }
}

/// The same double-integrator closed loop run entirely in Rust (`steps` steps from `x0`), for
/// the test to compare with the loop driven from Python, bit for bit.
#[pyfunction]
fn double_integrator_loop_in_rust(x0: [f64; 2], steps: usize) -> PyResult<Vec<f64>> {
    let mut c = DoubleIntegratorMpc::new();
    let mut x = x0;
    let mut us = Vec::with_capacity(steps);
    for _ in 0..steps {
        let s = c
            .step(&x)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let u = s.u[0];
        us.push(u);
        x = [x[0] + 0.1 * x[1] + 0.005 * u, x[1] + 0.1 * u];
    }
    Ok(us)
}

#[pymodule]
fn mpc_python(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyDoubleIntegratorMpc>()?;
    m.add_class::<PyPendulum>()?;
    m.add_function(wrap_pyfunction!(double_integrator_loop_in_rust, m)?)?;
    Ok(())
}
