//! Control core of wmr-slip (pure Rust, no I/O).
