//! The two files made from the parameter declarations — the commented default configuration
//! (`services/controller/config/default.toml`) and the parameter reference
//! (`docs/parameters.md`) — are what the declarations make today. Regenerate both with
//! `WMR_WRITE_PARAMS=1 cargo test --release -p wmr-controller --test parameter_files`.

use std::path::{Path, PathBuf};

use wmr_controller::config::ServiceConfig;

const TOML_HEADER: &str = "\
wmr-controller default configuration. Generated from the parameter declarations (the
`#[param]` of each field); do not edit: WMR_WRITE_PARAMS=1 cargo test --release -p
wmr-controller --test parameter_files rewrites it, and that test fails when it differs.
Every key is optional, except that the service refuses a file without
controller.torque_limit (set it to the base's actuator limit). Each key shows its default,
its unit in brackets and its accepted range; docs/parameters.md has the same as tables.
";

const DOCS_HEADER: &str = "\
# Parameters

Every key of the controller service's configuration file, with its type, default, unit and
accepted range. This page and `services/controller/config/default.toml` are generated from the
one declaration of each parameter (the `#[param]` on its field, `protocol/params`); a test
fails when either differs from the declarations (docs/architecture.md, \"Add a parameter\").
Every key is optional except `controller.torque_limit`. A value outside its range is refused at
start with its dotted key named; what a range cannot say (robot ids, one value against
another) is checked beside the section's code.

";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn check_or_write(path: &Path, made: &str) {
    if std::env::var_os("WMR_WRITE_PARAMS").is_some() {
        std::fs::write(path, made).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == made,
        "{} is not what the declarations make: regenerate it with WMR_WRITE_PARAMS=1 \
         (first differing line: {:?})",
        path.display(),
        committed
            .lines()
            .zip(made.lines())
            .find(|(a, b)| a != b)
            .map(|(a, b)| format!("{a} ≠ {b}"))
    );
}

#[test]
fn default_toml_is_what_the_declarations_make() {
    let made = wmr_params::toml_document::<ServiceConfig>(TOML_HEADER);
    let path = root().join("services/controller/config/default.toml");
    check_or_write(&path, &made);
    // And it is the built-in default, key by key, and loads as the service would load it.
    let written: toml::Value = toml::from_str(&made).unwrap();
    assert_eq!(
        written,
        toml::Value::try_from(ServiceConfig::default()).unwrap()
    );
    ServiceConfig::load(&path).expect("the default file loads and validates");
}

#[test]
fn the_parameter_reference_is_what_the_declarations_make() {
    let made = format!(
        "{DOCS_HEADER}{}",
        wmr_params::markdown_tables::<ServiceConfig>()
    );
    check_or_write(&root().join("docs/parameters.md"), made.trim_end());
}

#[test]
fn every_declared_default_passes_its_own_range() {
    ServiceConfig::default()
        .validate()
        .expect("the declared defaults are valid");
}
