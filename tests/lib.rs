//! End-to-end tests of the r4 workspace live in this package's test targets.
