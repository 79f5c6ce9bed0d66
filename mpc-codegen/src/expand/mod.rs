//! Macro entry points (the proc-macro crate is a thin shell over these).

/// The attribute macros the CLI knows.
pub const MACROS: &[crate::inspect::Macro] = &[];
