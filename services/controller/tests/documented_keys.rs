//! Every configuration key the documentation names (`service.…`, `limits.…`, `controller.…` in
//! backticks in README.md, docs/*.md and protocol/README.md) is a key the service accepts,
//! so no document can point a user at a key that does not exist.

use std::path::Path;

use wmr_controller::config::ServiceConfig;

fn documented_keys() -> Vec<(String, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = vec![root.join("README.md"), root.join("protocol/README.md")];
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            files.push(p);
        }
    }
    let mut keys = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for chunk in text.split('`').skip(1).step_by(2) {
            let is_key = ["service.", "limits.", "controller."]
                .iter()
                .any(|p| chunk.starts_with(p))
                && chunk
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || c == '.')
                && !chunk.ends_with(".md")
                && !chunk.ends_with(".rs")
                && !chunk.ends_with(".json5");
            if is_key {
                keys.push((f.display().to_string(), chunk.to_string()));
            }
        }
    }
    keys
}

/// Whether `[table]\nkey = value` is accepted for some value of a plausible type (a key of an
/// `Option` field has no default value to copy).
fn accepted(path: &str) -> bool {
    let (table, key) = path.rsplit_once('.').expect("a dotted key");
    ["1.0", "1", "true", "\"x\"", "[1.0]"].iter().any(|v| {
        let text = format!("[{table}]\n{key} = {v}\n");
        match toml::from_str::<ServiceConfig>(&text) {
            Ok(_) => true,
            Err(e) => !e.to_string().contains("unknown field"),
        }
    })
}

#[test]
fn every_documented_key_exists() {
    let keys = documented_keys();
    assert!(
        keys.len() >= 10,
        "the scan finds the documented keys: {keys:?}"
    );
    let missing: Vec<_> = keys.iter().filter(|(_, k)| !accepted(k)).collect();
    assert!(
        missing.is_empty(),
        "documented but not accepted: {missing:?}"
    );
    assert!(!accepted("service.dispatch"), "the check can fail");
}
