//! Compile-fail tests of the macro front-end: one targeted message per file, spanned on the
//! user's token (`tests/ui/NAME.rs` + `NAME.stderr`). Regenerate with `TRYBUILD=overwrite` and
//! read every `.stderr` before committing.

#[test]
fn ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
    // Odd but valid declarations compile under `deny(warnings)` and run.
    t.pass("tests/ui_pass/*.rs");
}
