//! dynamocap codegen (host only): loads and validates a model directory (URDF +
//! `model.toml`), owns run-time models for the host, and emits straight-line Rust
//! dynamics code with the model's constants folded in.
#![warn(missing_docs)]

mod coupled;
mod derivative_buffers;
pub mod emit;
pub mod files;
pub mod load;
pub mod model;
pub mod runtime;
pub mod show;

pub use load::{load_from_text, load_model_dir, LoadError, LoadErrorKind, LoadOptions};
pub use model::LoadedModel;
pub use runtime::{velocity_from_gyros, DerivativeBuffers, HostModel};
pub use show::describe;
