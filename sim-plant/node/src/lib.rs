//! Plant process.
