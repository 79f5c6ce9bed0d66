"""Test of the PyO3 bindings (python/run_test.sh builds the module first).

The double integrator driven from Python must give exactly the inputs of the same loop run in
Rust, respect |u| <= 1 and reach the origin; the pendulum's law from Python must swing it up
and refuse a non-finite state."""
import math
import sys

import mpc_python as m


def double_integrator():
    nx, nu, n = m.DoubleIntegratorMpc.sizes()
    assert (nx, nu, n) == (2, 1, 50), (nx, nu, n)
    c = m.DoubleIntegratorMpc()
    x = [5.0, 0.0]
    us = []
    for k in range(120):
        u, status, iters = c.step(x)
        assert status == "Solved", (k, status)
        assert -1.0 <= u[0] <= 1.0, (k, u)
        assert len(c.u_seq()) == 50
        us.append(u[0])
        x = [x[0] + 0.1 * x[1] + 0.005 * u[0], x[1] + 0.1 * u[0]]
    rust = m.double_integrator_loop_in_rust([5.0, 0.0], 120)
    assert us == rust, "Python-driven loop differs from the Rust loop"
    assert abs(x[0]) < 1e-3 and abs(x[1]) < 1e-3, x
    try:
        c.step([float("nan"), 0.0])
    except ValueError as e:
        assert "finite" in str(e), e
    else:
        raise AssertionError("a NaN state was accepted")
    # Run-time bounds: a derated input from now on; bad bounds raise and change nothing.
    c = m.DoubleIntegratorMpc()
    for bad in (([0.5], [0.4]), ([float("nan")], [1.0])):
        try:
            c.set_input_bounds(*bad)
        except ValueError:
            pass
        else:
            raise AssertionError(f"bad bounds {bad} were accepted")
    c.set_input_bounds([-0.3], [0.3])
    u, status, _ = c.step([5.0, 0.0])
    assert status == "Solved" and u[0] == -0.3, (u, status)
    print(f"python double_integrator steps=120 final=[{x[0]:.2e}, {x[1]:.2e}] identical_to_rust=yes")


def pendulum():
    p = m.Pendulum(2.0, 0.5, 9.81)
    x, dt = [0.0, 0.0], 1e-3
    for _ in range(5000):
        u = p.control(x, math.pi)
        # RK4 with u held.
        def add(a, b, h):
            return [a[0] + h * b[0], a[1] + h * b[1]]
        k1 = p.dynamics(x, u)
        k2 = p.dynamics(add(x, k1, dt / 2), u)
        k3 = p.dynamics(add(x, k2, dt / 2), u)
        k4 = p.dynamics(add(x, k3, dt), u)
        x = [x[i] + dt / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(2)]
    assert abs(x[0] - math.pi) < 1e-3, x
    try:
        p.control([float("inf"), 0.0], 0.0)
    except ArithmeticError:
        pass
    else:
        raise AssertionError("an infinite state was accepted")
    print(f"python pendulum t=5s error={x[0] - math.pi:.1e}")


if __name__ == "__main__":
    double_integrator()
    pendulum()
    sys.exit(0)
