//! The crate graph is the diagram's: no system imports another, no crate imports upward, no
//! cycle (dev-dependencies included). Read from `cargo metadata`, the real resolved graph.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// The workspace root and `cargo metadata --no-deps` of it.
fn metadata() -> (std::path::PathBuf, serde_json::Value) {
    let root = wmr_tests::scenario("x")
        .ancestors()
        .nth(3)
        .expect("workspace root")
        .to_path_buf();
    let out = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--offline",
            "--no-deps",
        ])
        .current_dir(&root)
        .output()
        .expect("cargo metadata");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (root, serde_json::from_slice(&out.stdout).unwrap())
}

/// Workspace crate → the workspace crates it depends on directly (any kind: normal, dev,
/// build).
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let (_, meta) = metadata();
    let members: BTreeSet<String> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap().to_string())
        .collect();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d["name"].as_str().unwrap().to_string())
                .filter(|n| members.contains(n))
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

/// Workspace crate → its directory relative to the workspace root (`sim-plant/node`).
fn dirs() -> BTreeMap<String, String> {
    let (root, meta) = metadata();
    let root = root.canonicalize().unwrap();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = std::path::Path::new(p["manifest_path"].as_str().unwrap());
            let dir = manifest.parent().unwrap().canonicalize().unwrap();
            let rel = dir
                .strip_prefix(&root)
                .unwrap()
                .to_string_lossy()
                .to_string();
            (p["name"].as_str().unwrap().to_string(), rel)
        })
        .collect()
}

fn closure(g: &BTreeMap<String, BTreeSet<String>>, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![from.to_string()];
    while let Some(n) = stack.pop() {
        for d in g.get(&n).into_iter().flatten() {
            if seen.insert(d.clone()) {
                stack.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn no_system_depends_on_another() {
    let g = graph();
    let never = |krate: &str, forbidden: &[&str]| {
        let c = closure(&g, krate);
        for f in forbidden {
            assert!(!c.contains(*f), "{krate} depends on {f} (closure {c:?})");
        }
    };
    // The plant and the control core know the model and the parameter declarations only.
    never(
        "wmr-sim",
        &[
            "wmr-control",
            "wmr-controller",
            "wmr-planner",
            "wmr-protocol",
        ],
    );
    let model_and_params =
        BTreeSet::from(["wmr-model", "wmr-params", "wmr-params-derive"].map(String::from));
    assert_eq!(closure(&g, "wmr-sim"), model_and_params);
    assert_eq!(closure(&g, "wmr-control"), model_and_params);
    never(
        "wmr-plant",
        &["wmr-control", "wmr-controller", "wmr-planner", "wmr-loop"],
    );
    never(
        "wmr-controller",
        &["wmr-sim", "wmr-plant", "wmr-planner", "wmr-loop"],
    );
    never(
        "wmr-planner",
        &["wmr-control", "wmr-controller", "wmr-sim", "wmr-plant"],
    );
    never(
        "wmr-protocol",
        &["wmr-model", "wmr-control", "wmr-sim", "wmr-link"],
    );
    never("wmr-model", &["wmr-protocol", "wmr-control", "wmr-sim"]);
    // The ROS 2 message layer is pure: it knows no other crate of the workspace.
    assert_eq!(closure(&g, "wmr-ros2"), BTreeSet::new());
    // Only the closed-loop crate (scenarios, wmr-eval, the demo and the latency bench) and the
    // integration tests above it join plant, planner and controller.
    for (krate, deps) in &g {
        if deps.contains("wmr-sim") && deps.contains("wmr-control") {
            assert!(
                krate == "wmr-loop" || closure(&g, krate).contains("wmr-loop"),
                "{krate} joins plant and controller outside the closed-loop crate"
            );
        }
        assert!(
            !closure(&g, krate).contains(krate),
            "{krate} is in a dependency cycle"
        );
    }
    assert!(g.contains_key("wmr-loop") && !g.contains_key("wmr-latency"));
}

/// The layout's direction: the plant (`sim-plant/`) and the protocol (`protocol/`) import
/// nothing from `services/`; what all systems share (the model, the Zenoh link) lives under
/// `protocol/`.
#[test]
fn no_arrow_runs_back_up_the_layout() {
    let (g, dirs) = (graph(), dirs());
    let under =
        |krate: &str, top: &str| dirs[krate] == top || dirs[krate].starts_with(&format!("{top}/"));
    for krate in g.keys() {
        if !(under(krate, "sim-plant") || under(krate, "protocol")) {
            continue;
        }
        for dep in closure(&g, krate) {
            assert!(
                !under(&dep, "services"),
                "{krate} ({}) depends on {dep} ({})",
                dirs[krate],
                dirs[&dep]
            );
        }
    }
    assert!(under("wmr-plant", "sim-plant") && under("wmr-model", "protocol"));
}
