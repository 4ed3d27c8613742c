//! The command line's workflows without the command line: each reads its inputs, does the
//! work and writes its files (atomically, see [`crate::io::staged`]), hands warnings and
//! progress to an [`crate::observer::Observer`] and returns what the `dynamocap` binary
//! formats and prints. `evaluate`'s workflow is [`crate::evaluate`].

pub mod calibrate;
pub mod decode;
pub mod demo;
pub mod derive_config;
pub mod emit;
pub mod faults;
pub mod model_eval;
pub mod run;
pub mod simulate;
pub mod starting_config;
pub mod tune;
