//! `const fn`s that expand the packed forms in which `#[linear_mpc]` emits its large public
//! tables (H, B̄) that the step never reads: rustc then parses a fraction of the literals, and
//! expands a table only if the user's code reads it (associated consts are evaluated lazily).

/// The n×n symmetric matrix (row-major) whose upper triangle, row by row, is `upper`.
pub const fn symmetric<const L: usize>(upper: &[f64], n: usize) -> [f64; L] {
    assert!(L == n * n && upper.len() == n * (n + 1) / 2);
    let mut out = [0.0; L];
    let (mut i, mut k) = (0, 0);
    while i < n {
        let mut j = i;
        while j < n {
            out[i * n + j] = upper[k];
            out[j * n + i] = upper[k];
            k += 1;
            j += 1;
        }
        i += 1;
    }
    out
}

/// The n×n lower-triangular matrix (row-major) whose lower triangle, row by row, is `lower`
/// (zeros above the diagonal): the inverse factor L⁻¹ of H, which the step reads.
pub const fn lower_triangular<const L: usize>(lower: &[f64], n: usize) -> [f64; L] {
    assert!(L == n * n && lower.len() == n * (n + 1) / 2);
    let mut out = [0.0; L];
    let (mut i, mut k) = (0, 0);
    while i < n {
        let mut j = 0;
        while j <= i {
            out[i * n + j] = lower[k];
            k += 1;
            j += 1;
        }
        i += 1;
    }
    out
}

/// The block lower-triangular Toeplitz matrix of `horizon`×`horizon` blocks of n×m (B̄ of
/// (2.132), row-major, N·n × N·m) whose first block column (N·n × m, row-major) is `col`:
/// block (i, j) is block i − j of the column for i ≥ j, zero above.
pub const fn block_toeplitz<const L: usize>(
    col: &[f64],
    n: usize,
    m: usize,
    horizon: usize,
) -> [f64; L] {
    let cols = horizon * m;
    assert!(L == horizon * n * cols && col.len() == horizon * n * m);
    let mut out = [0.0; L];
    let mut r = 0;
    while r < horizon * n {
        let (i, rr) = (r / n, r % n);
        let mut j = 0;
        while j <= i {
            let mut c = 0;
            while c < m {
                out[r * cols + j * m + c] = col[((i - j) * n + rr) * m + c];
                c += 1;
            }
            j += 1;
        }
        r += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expand() {
        const S: [f64; 9] = symmetric(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 3);
        assert_eq!(S, [1.0, 2.0, 3.0, 2.0, 4.0, 5.0, 3.0, 5.0, 6.0]);
        // n = 2, m = 1, N = 2: blocks P0 = [a; b], P1 = [c; d].
        const T: [f64; 8] = block_toeplitz(&[1.0, 2.0, 3.0, 4.0], 2, 1, 2);
        assert_eq!(T, [1.0, 0.0, 2.0, 0.0, 3.0, 1.0, 4.0, 2.0]);
        const L: [f64; 9] = lower_triangular(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], 3);
        assert_eq!(L, [1.0, 0.0, 0.0, 2.0, 3.0, 0.0, 4.0, 5.0, 6.0]);
    }
}
