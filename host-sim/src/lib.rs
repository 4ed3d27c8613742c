//! dynamocap host library.
