//! Compile errors of `#[linear_mpc]` declarations, one targeted message per file
//! (`tests/ui/mpc_*.rs` with its `.stderr`).

#[test]
fn linear_mpc_compile_errors() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/mpc_*.rs");
}
