//! Model loading and code generation (host only).
