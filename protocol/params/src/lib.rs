//! Parameters declared once.
//!
//! Every configuration struct of wmr-slip derives [`Params`]: each field carries its default,
//! unit and range in `#[param(...)]` and its description in its doc comment (the struct's doc
//! is its section's). Made from that one declaration, and nowhere else written:
//!
//! - `Default` (the derive writes it),
//! - the range checks ([`Params::check_ranges`], named by dotted key: `controller.robust.chi`),
//! - the commented TOML of the defaults ([`toml_document`]),
//! - the docs' parameter tables ([`markdown_tables`]).
//!
//! What a range cannot say (one value against another, a matrix that must be invertible) stays
//! in the owning crate's `validate`, beside the struct.

mod markdown;
mod range;
mod toml_doc;

pub use markdown::markdown_tables;
pub use range::{check, Numbers, ParamError, Range};
pub use toml_doc::toml_document;
pub use wmr_params_derive::Params;

/// A configuration section whose fields are declared parameters.
pub trait Params: Default + serde::Serialize {
    /// The section's description (the struct's doc comment).
    const DOC: &'static str;
    /// Checks every declared range, recursing into sub-sections; `path` is this section's
    /// dotted key (`""` at the top), so that an error names the full key.
    fn check_ranges(&self, path: &str) -> Result<(), ParamError>;
    /// The declarations of this section's keys and sub-sections, in declaration order.
    fn declarations() -> Vec<Declaration>;
}

/// One key (or sub-section) of a section, as declared.
#[derive(Clone, Copy, Debug)]
pub struct Declaration {
    /// The key.
    pub key: &'static str,
    /// The Rust type, as written (last path segment).
    pub ty: &'static str,
    /// Unit (`"m"`, `"N·m"`, `"1"`; empty where none applies: names, flags, choices).
    pub unit: &'static str,
    /// Accepted range of every number in the value (`None`: any value of the type).
    pub range: Option<Range>,
    /// The description (the field's doc comment).
    pub doc: &'static str,
    /// `Some` for a sub-section: its own table.
    pub section: Option<Section>,
}

/// A sub-section's declarations.
#[derive(Clone, Copy, Debug)]
pub struct Section {
    /// Its description.
    pub doc: &'static str,
    /// Its keys.
    pub declarations: fn() -> Vec<Declaration>,
}

/// `path.key` (or `key` at the top).
pub fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}
