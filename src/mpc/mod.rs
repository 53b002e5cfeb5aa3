//! mpc.
