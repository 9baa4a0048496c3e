//! What one declaration makes: the default, the range check naming the key, the commented
//! TOML and the docs table; and a bad default is caught by the check, by name.

use serde::{Deserialize, Serialize};
use wmr_params::{markdown_tables, toml_document, Params};

/// Inner section.
#[derive(Serialize, Deserialize, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
struct Inner {
    /// A gain.
    #[param(default = 2.0, unit = "1/s", range = "(0, inf)")]
    gain: f64,
    /// Per-wheel scale.
    #[param(default = [1.0, 1.0], unit = "1", range = "[0.5, 2]")]
    scale: [f64; 2],
}

/// Outer section.
#[derive(Serialize, Deserialize, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
struct Outer {
    /// A name.
    #[param(default = "r1".to_string())]
    name: String,
    /// An optional limit; unset by default.
    #[param(default = None, unit = "m/s", range = "(0, inf)")]
    limit: Option<f64>,
    /// Set by the caller, not a key.
    #[param(skip, default = 7)]
    #[serde(skip)]
    hidden: u32,
    /// The inner section.
    #[param(section)]
    inner: Inner,
}

#[test]
fn the_default_is_the_declared_one_and_passes_its_ranges() {
    let o = Outer::default();
    assert_eq!(o.inner.gain, 2.0);
    assert_eq!(o.hidden, 7);
    assert_eq!(o.limit, None);
    o.check_ranges("top").unwrap();
}

#[test]
fn a_value_out_of_range_is_named_by_its_full_key() {
    let mut o = Outer::default();
    o.inner.scale[1] = 3.0;
    let e = o.check_ranges("top").unwrap_err().to_string();
    assert_eq!(e, "top.inner.scale = 3 is outside its range [0.5, 2]");
    o.inner.scale[1] = 1.0;
    o.limit = Some(f64::NAN);
    assert!(o
        .check_ranges("")
        .unwrap_err()
        .to_string()
        .starts_with("limit = NaN"));
}

/// A parameter added with a default outside its own range.
#[derive(Serialize, Deserialize, Debug, PartialEq, Params)]
#[serde(default, deny_unknown_fields)]
struct BadDefault {
    /// Fine.
    #[param(default = 1.0, unit = "s", range = "(0, 10]")]
    period_s: f64,
    /// Wrong: a time constant declared negative.
    #[param(default = -0.01, unit = "s", range = "(0, inf)")]
    new_tau_s: f64,
}

#[test]
fn a_parameter_added_with_a_bad_default_fails_validation_with_its_name() {
    let e = BadDefault::default()
        .check_ranges("controller.stage")
        .unwrap_err();
    assert_eq!(e.key, "controller.stage.new_tau_s");
    assert_eq!(e.value, -0.01);
}

#[test]
fn the_toml_document_is_the_defaults_with_their_declarations_and_reads_back() {
    let text = toml_document::<Outer>("header line");
    for want in [
        "# header line\n",
        "# Outer section.\n",
        "# A name.\nname = \"r1\"\n",
        "# limit = (unset by default)  # [m/s] ∈ (0, ∞)\n",
        "\n# Inner section.\n",
        "[inner]\n# A gain.\ngain = 2.0  # [1/s] ∈ (0, ∞)\n",
        "scale = [1.0, 1.0]  # [1] ∈ [0.5, 2]\n",
    ] {
        assert!(text.contains(want), "missing {want:?} in\n{text}");
    }
    assert!(!text.contains("hidden"), "a skipped field is not a key");
    let back: Outer = toml::from_str(&text).unwrap();
    assert_eq!(back, Outer::default());
}

#[test]
fn the_docs_table_has_a_row_per_key() {
    let md = markdown_tables::<Outer>();
    assert!(
        md.contains("| `gain` | `f64` | `2.0` | [1/s] ∈ (0, ∞) | A gain. |"),
        "{md}"
    );
    assert!(md.contains("| `limit` | `Option<f64>` | unset |"), "{md}");
    assert!(md.contains("### `[inner]`"), "{md}");
}
