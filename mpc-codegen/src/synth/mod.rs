//! Stage 3, synthesise: control laws from the analysis (the feedback-linearising law and its
//! outer loop).

pub mod feedback;
