//! The behaviour table: every scenario of `sim-plant/scenarios/`, every controller, in torque
//! and in velocity output (where the scenario's base allows it), run closed loop in one
//! process; each run's whole `wmr-eval --json` summary (max and RMS errors, slip-estimate
//! errors, peak torque, chatter, traction figures; not the wall time) must equal the committed
//! `tests/golden/behaviour.jsonl` exactly, every number bit for bit (serde_json writes f64 in
//! its shortest round-trip form).
//!
//! It pins the controller's behaviour through changes that must not alter it (a refactor, a
//! new seam). A change that is meant to alter behaviour rewrites the table and shows the
//! difference in review:
//!
//! ```text
//! WMR_WRITE_BEHAVIOUR=1 cargo test --release -p wmr-loop --test behaviour_table
//! git diff services/closed-loop/tests/golden/behaviour.jsonl
//! ```

use std::path::PathBuf;

use rayon::prelude::*;
use serde_json::Value;
use wmr_control::ControllerKind;
use wmr_loop::{run_closed_loop, Output, Scenario};

fn golden() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/behaviour.jsonl")
}

/// Every (scenario file, output) pair, sorted by file name; outputs a scenario refuses (a
/// torque-only base) are left out.
fn cases() -> Vec<(String, Output, Scenario)> {
    let dir = wmr_loop::procs::workspace_root().join("sim-plant/scenarios");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scenarios")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        let s = Scenario::load(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        for o in [Output::Torque, Output::Velocity] {
            if let Ok(so) = s.clone().with_output(o) {
                out.push((name.clone(), o, so));
            }
        }
    }
    out
}

/// One JSON line per run: file, output, and the summary without its wall time.
fn rows() -> Vec<String> {
    let cases = cases();
    let runs: Vec<(usize, ControllerKind)> = (0..cases.len())
        .flat_map(|i| ControllerKind::ALL.iter().map(move |&k| (i, k)))
        .collect();
    runs.par_iter()
        .map(|&(i, kind)| {
            let (file, output, s) = &cases[i];
            let (sum, _) = run_closed_loop(s, kind);
            let mut v = serde_json::to_value(&sum).expect("summary serialises");
            let m = v.as_object_mut().expect("object");
            m.remove("wall_s");
            let mut line = serde_json::Map::new();
            line.insert("file".into(), Value::from(file.as_str()));
            line.insert("output".into(), Value::from(output.name()));
            line.extend(m.clone());
            serde_json::to_string(&line).expect("line")
        })
        .collect()
}

#[test]
fn every_scenario_behaves_exactly_as_the_committed_table_says() {
    let now = rows();
    if std::env::var("WMR_WRITE_BEHAVIOUR").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(golden().parent().unwrap()).expect("golden dir");
        std::fs::write(golden(), now.join("\n") + "\n").expect("write the table");
        eprintln!("wrote {} runs to {}", now.len(), golden().display());
        return;
    }
    let text = std::fs::read_to_string(golden()).expect("the committed table");
    let key = |line: &str| {
        let v: Value = serde_json::from_str(line).expect("a JSON line");
        format!("{} {} {}", v["file"], v["output"], v["controller"])
    };
    let before: std::collections::BTreeMap<String, &str> =
        text.lines().map(|l| (key(l), l)).collect();
    let after: std::collections::BTreeMap<String, &str> =
        now.iter().map(|l| (key(l), l.as_str())).collect();
    let mut report = Vec::new();
    for (k, b) in &before {
        match after.get(k) {
            None => report.push(format!("{k}: in the table, not run")),
            Some(a) if a != b => report.push(format!("{k}:\n  committed {b}\n  now       {a}")),
            Some(_) => {}
        }
    }
    for k in after.keys().filter(|k| !before.contains_key(*k)) {
        report.push(format!("{k}: run, not in the table"));
    }
    assert!(
        report.is_empty(),
        "{} of {} runs differ from the committed behaviour table (a change meant to alter \
         behaviour rewrites it, see the module doc):\n{}",
        report.len(),
        now.len(),
        report[..report.len().min(8)].join("\n")
    );
    eprintln!("{} runs, all identical to the committed table", now.len());
}
