//! The closed-loop examples of `mpc` (`cargo run --release --example NAME` from the repository
//! root). This library is empty: each example is one file beside it, sharing `common/`.
