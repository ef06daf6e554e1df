//! Built-in simulators that make rated data with nothing but this crate.

pub mod arm;
