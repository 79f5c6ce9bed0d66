//! Taylor-mode Lie derivatives: truncated power series along the flow of ẋ = f(x).
//!
//! Along the solution x(t) of ẋ = f(x) from x(0) = x, every smooth φ satisfies
//! φ(x(t)) = Σₖ L_f^k φ(x)·tᵏ/k!, so the Lie derivatives (2.166) of an output h are k! times the
//! Taylor coefficients of h(x(t)). Those coefficients are computed here by the recurrences of
//! automatic differentiation in Taylor mode (Griewank & Walther, *Evaluating Derivatives*, ch. 13):
//! coefficient k of every intermediate quantity of f and h from the coefficients ≤ k of its
//! operands, and x_{k+1} = f(x(t))_k / (k + 1). For K coefficients and an expression graph of
//! s operations this costs O(s·K²) operations and O(s) code — where differentiating the
//! expressions symbolically multiplies their size at every order.
//!
//! The compiler lowers f and h to a program of the operations below, each writing coefficient
//! `k` of one *slot* (a row of a `[[T; K]]` table) from slots computed before it; the emitted
//! code runs that program once per k = 0 … K − 1 (`mpc_codegen::expr::jet`, which also runs it
//! at compile time with `f64`, through these same functions, to check it against the symbolic
//! derivatives). Division by a zero leading coefficient, logarithms or roots outside their domain
//! give non-finite coefficients, exactly where the symbolic derivatives are not finite either;
//! the emitted law reports them as a status.

use crate::Real;

/// `s[dst]_k = c·[k = 0] + Σ wᵢ·s[aᵢ]_k`: a linear combination.
#[inline]
pub fn lin<T: Real, const K: usize>(
    s: &mut [[T; K]],
    dst: usize,
    c: T,
    terms: &[(usize, T)],
    k: usize,
) {
    let mut acc = if k == 0 { c } else { T::zero() };
    for &(a, w) in terms {
        acc += w * s[a][k];
    }
    s[dst][k] = acc;
}

/// `s[dst] = s[a]·s[b]`: the Cauchy product.
#[inline]
pub fn mul<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, b: usize, k: usize) {
    let mut acc = T::zero();
    for j in 0..=k {
        acc += s[a][j] * s[b][k - j];
    }
    s[dst][k] = acc;
}

/// `s[dst] = s[a] / s[b]`: c_k = (a_k − Σ_{j=1..k} b_j·c_{k−j}) / b_0.
#[inline]
pub fn div<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, b: usize, k: usize) {
    let mut acc = s[a][k];
    for j in 1..=k {
        acc -= s[b][j] * s[dst][k - j];
    }
    s[dst][k] = acc / s[b][0];
}

/// `Σ_{j=1..k} j·a_j·b_{k−j} / k`: the coefficient k of ∫ a′·b for the functions whose
/// derivative is a product with the argument's derivative (exp, sin, cos, tanh, tan).
#[inline]
fn chain<T: Real, const K: usize>(s: &[[T; K]], a: usize, b: usize, k: usize) -> T {
    let mut acc = T::zero();
    for j in 1..=k {
        acc += T::lit(j as f64) * s[a][j] * s[b][k - j];
    }
    acc / T::lit(k as f64)
}

/// `s[dst] = exp(s[a])`: e′ = e·a′.
#[inline]
pub fn exp<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, k: usize) {
    s[dst][k] = if k == 0 {
        s[a][0].exp()
    } else {
        chain(s, a, dst, k)
    };
}

/// `s[sin] = sin(s[a])`, `s[cos] = cos(s[a])` together: sin′ = cos·a′, cos′ = −sin·a′.
#[inline]
pub fn sin_cos<T: Real, const K: usize>(
    s: &mut [[T; K]],
    sin: usize,
    cos: usize,
    a: usize,
    k: usize,
) {
    if k == 0 {
        let (sv, cv) = s[a][0].sin_cos();
        s[sin][0] = sv;
        s[cos][0] = cv;
    } else {
        let sk = chain(s, a, cos, k);
        let ck = -chain(s, a, sin, k);
        s[sin][k] = sk;
        s[cos][k] = ck;
    }
}

/// `s[dst] = tanh(s[a])` (`sign = −1`) or `tan(s[a])` (`sign = +1`), with `s[w] = 1 + sign·s[dst]²`:
/// t′ = w·a′.
#[inline]
pub fn tanh_tan<T: Real, const K: usize>(
    s: &mut [[T; K]],
    dst: usize,
    w: usize,
    a: usize,
    sign: T,
    k: usize,
) {
    s[dst][k] = if k == 0 {
        if sign < T::zero() {
            s[a][0].tanh()
        } else {
            s[a][0].tan()
        }
    } else {
        chain(s, a, w, k)
    };
    let mut sq = T::zero();
    for j in 0..=k {
        sq += s[dst][j] * s[dst][k - j];
    }
    s[w][k] = if k == 0 { T::one() } else { T::zero() } + sign * sq;
}

/// `s[dst] = ln(s[a])`: l_k = (a_k − Σ_{j=1..k−1} j·l_j·a_{k−j} / k) / a_0.
#[inline]
pub fn ln<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, k: usize) {
    if k == 0 {
        s[dst][0] = s[a][0].ln();
        return;
    }
    let mut acc = T::zero();
    for j in 1..k {
        acc += T::lit(j as f64) * s[dst][j] * s[a][k - j];
    }
    s[dst][k] = (s[a][k] - acc / T::lit(k as f64)) / s[a][0];
}

/// `s[dst] = √s[a]`: q_k = (a_k − Σ_{j=1..k−1} q_j·q_{k−j}) / (2·q_0).
#[inline]
pub fn sqrt<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, k: usize) {
    if k == 0 {
        s[dst][0] = s[a][0].sqrt();
        return;
    }
    let mut acc = T::zero();
    for j in 1..k {
        acc += s[dst][j] * s[dst][k - j];
    }
    s[dst][k] = (s[a][k] - acc) / (T::lit(2.0) * s[dst][0]);
}

/// `s[dst] = |s[a]|` = sign(a_0)·a where a_0 ≠ 0; its derivatives at a_0 = 0 are not defined
/// (NaN, as the symbolic a/|a|).
#[inline]
pub fn abs<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, k: usize) {
    let a0 = s[a][0];
    s[dst][k] = if k == 0 {
        a0.abs()
    } else if a0 == T::zero() {
        T::nan()
    } else {
        a0.signum() * s[a][k]
    };
}

/// `s[dst] = s[a]^p` for a constant exponent p (a_0 ≠ 0):
/// c_k = Σ_{j=1..k} (p·j − (k − j))·a_j·c_{k−j} / (k·a_0).
#[inline]
pub fn powf<T: Real, const K: usize>(s: &mut [[T; K]], dst: usize, a: usize, p: T, k: usize) {
    if k == 0 {
        s[dst][0] = s[a][0].powf(p);
        return;
    }
    let mut acc = T::zero();
    for j in 1..=k {
        acc += (p * T::lit(j as f64) - T::lit((k - j) as f64)) * s[a][j] * s[dst][k - j];
    }
    s[dst][k] = acc / (T::lit(k as f64) * s[a][0]);
}

/// `s[dst] = atan2(s[y], s[x])` given `s[q] = x² + y²`: θ′·q = x·y′ − y·x′, so
/// k·θ_k·q_0 = Σ_{i=0..k−1} (k − i)(x_i·y_{k−i} − y_i·x_{k−i}) − Σ_{j=1..k−1} j·θ_j·q_{k−j}.
#[inline]
pub fn atan2<T: Real, const K: usize>(
    s: &mut [[T; K]],
    dst: usize,
    y: usize,
    x: usize,
    q: usize,
    k: usize,
) {
    if k == 0 {
        s[dst][0] = s[y][0].atan2(s[x][0]);
        return;
    }
    let mut acc = T::zero();
    for i in 0..k {
        acc += T::lit((k - i) as f64) * (s[x][i] * s[y][k - i] - s[y][i] * s[x][k - i]);
    }
    for j in 1..k {
        acc -= T::lit(j as f64) * s[dst][j] * s[q][k - j];
    }
    s[dst][k] = acc / (T::lit(k as f64) * s[q][0]);
}

/// A state's coefficient from the flow: x_k = f(x(t))_{k−1} / k (k ≥ 1; x_0 is the state).
#[inline]
pub fn integrate<T: Real, const K: usize>(s: &mut [[T; K]], x: usize, f: usize, k: usize) {
    if k > 0 {
        s[x][k] = s[f][k - 1] / T::lit(k as f64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Series of t ↦ φ(x0 + t) for one slot a = x0 + t.
    fn series<const K: usize>(x0: f64, op: impl Fn(&mut [[f64; K]], usize)) -> [f64; K] {
        let mut s = [[0.0; K]; 4];
        s[0][0] = x0;
        if K > 1 {
            s[0][1] = 1.0;
        }
        for k in 0..K {
            op(&mut s, k);
        }
        s[1]
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }

    #[test]
    fn elementary_series_match_their_derivatives() {
        // exp(0.3 + t) = e^0.3 Σ tᵏ/k!
        let e = series::<5>(0.3, |s, k| exp(s, 1, 0, k));
        let f = [1.0, 1.0, 2.0, 6.0, 24.0];
        for k in 0..5 {
            close(e[k], 0.3f64.exp() / f[k]);
        }
        // sin(0.3 + t): coefficients sin, cos, −sin/2, −cos/6
        let sn = series::<4>(0.3, |s, k| sin_cos(s, 1, 2, 0, k));
        close(sn[1], 0.3f64.cos());
        close(sn[2], -0.3f64.sin() / 2.0);
        close(sn[3], -0.3f64.cos() / 6.0);
        // ln(2 + t) = ln 2 + t/2 − t²/8 + t³/24
        let l = series::<4>(2.0, |s, k| ln(s, 1, 0, k));
        close(l[1], 0.5);
        close(l[2], -0.125);
        close(l[3], 1.0 / 24.0);
        // √(4 + t) = 2 + t/4 − t²/64
        let q = series::<3>(4.0, |s, k| sqrt(s, 1, 0, k));
        close(q[1], 0.25);
        close(q[2], -1.0 / 64.0);
        // (2 + t)^1.5: 2^1.5, 1.5·2^0.5, 0.375·2^−0.5
        let p = series::<3>(2.0, |s, k| powf(s, 1, 0, 1.5, k));
        close(p[1], 1.5 * 2f64.sqrt());
        close(p[2], 0.375 / 2f64.sqrt());
        // tanh′ = 1 − tanh², tanh″ = −2 tanh (1 − tanh²)
        let t = series::<3>(0.4, |s, k| tanh_tan(s, 1, 2, 0, -1.0, k));
        let th = 0.4f64.tanh();
        close(t[1], 1.0 - th * th);
        close(t[2], -th * (1.0 - th * th));
        // tan′ = 1 + tan²
        let t = series::<2>(0.4, |s, k| tanh_tan(s, 1, 2, 0, 1.0, k));
        close(t[1], 1.0 + 0.4f64.tan().powi(2));
    }

    #[test]
    fn products_quotients_and_atan2() {
        // a = 1 + t, b = 2 − t: a·b = 2 + t − t², a/b = 1/2 + 3t/4 + 3t²/8
        let mut s = [[0.0f64; 3]; 6];
        s[0] = [1.0, 1.0, 0.0];
        s[1] = [2.0, -1.0, 0.0];
        for k in 0..3 {
            mul(&mut s, 2, 0, 1, k);
            div(&mut s, 3, 0, 1, k);
            // q = a² + b² for atan2(a, b)
            mul(&mut s, 4, 0, 0, k);
            mul(&mut s, 5, 1, 1, k);
        }
        assert_eq!(s[2], [2.0, 1.0, -1.0]);
        close(s[3][1], 0.75);
        close(s[3][2], 0.375);
        let mut q = [[0.0f64; 3]; 4];
        q[0] = s[0];
        q[1] = s[1];
        for k in 0..3 {
            q[2][k] = s[4][k] + s[5][k];
            atan2(&mut q, 3, 0, 1, 2, k);
        }
        // d/dt atan2(1 + t, 2 − t) at 0 = (x·y′ − y·x′)/(x² + y²) = (2·1 − 1·(−1))/5
        close(q[3][0], 1f64.atan2(2.0));
        close(q[3][1], 0.6);
        // second coefficient by a central difference of the first derivative
        let d = |t: f64| {
            let (y, x) = (1.0 + t, 2.0 - t);
            (x + y) / (x * x + y * y)
        };
        let h = 1e-5;
        assert!((q[3][2] - (d(h) - d(-h)) / (4.0 * h)).abs() < 1e-8);
    }

    #[test]
    fn abs_has_no_derivative_at_zero() {
        let a = series::<2>(0.0, |s, k| abs(s, 1, 0, k));
        assert!(a[1].is_nan());
        let a = series::<2>(-2.0, |s, k| abs(s, 1, 0, k));
        assert_eq!(a, [2.0, -1.0]);
    }
}
