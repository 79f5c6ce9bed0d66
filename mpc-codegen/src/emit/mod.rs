//! Stage 4, emit: tokens and reports.

pub mod report;
