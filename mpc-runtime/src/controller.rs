//! The MPC step (filled below).
