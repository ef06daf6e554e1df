//! The sizes a network may have (re-exported by [`crate::mlp`]).

/// Most hidden layers a model may have.
pub const MAX_HIDDEN_LAYERS: usize = 4;

/// Widest layer (input or hidden) a runtime-shaped model may have; the forward
/// pass keeps two buffers of this many `f32` on the stack (8 KiB).
pub const MAX_WIDTH: usize = 1024;
