//! dynamocap host library.

pub mod io;
pub mod plot;
