//! A 1 002-run campaign through the real `wmr-eval` binary: the shipped Monte-Carlo sweep of
//! the paper's circle (`sim-plant/sweeps/paper-circle-mc.toml`, shortened to 6.5 s of robot
//! time so that both slip patches have begun), once whole and once as two shards merged. The
//! merged rows and summary equal the unsharded ones (the wall-time column aside), and every
//! run is counted once.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use wmr_loop::procs::{scratch_dir, workspace_root, Proc};

fn eval(args: &[&str]) -> String {
    let p = Proc::spawn(
        "wmr-eval",
        Command::new(env!("CARGO_BIN_EXE_wmr-eval"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit()),
    );
    let (status, stdout) = p.output(Duration::from_secs(600));
    assert!(
        status.is_some_and(|s| s.success()),
        "wmr-eval {args:?} failed ({status:?})\n{stdout}"
    );
    stdout
}

/// The CSV without its last column (wall time), line by line.
fn rows_without_wall(f: &Path) -> Vec<String> {
    std::fs::read_to_string(f)
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').expect("a CSV line").0.to_string())
        .collect()
}

fn sweep_file(dir: &Path) -> PathBuf {
    let shipped = workspace_root().join("sim-plant/sweeps/paper-circle-mc.toml");
    let text = std::fs::read_to_string(&shipped).unwrap();
    let scenario = workspace_root().join("sim-plant/scenarios/paper-circle-slip.toml");
    let text = text
        .replace(
            "scenario = \"../scenarios/paper-circle-slip.toml\"",
            &format!("scenario = {:?}", scenario.to_str().unwrap()),
        )
        .replace("[set]\n", "[set]\n\"plant.duration_s\" = 6.5\n");
    assert!(
        text.contains("plant.duration_s"),
        "the [set] table is there"
    );
    let f = dir.join("sweep.toml");
    std::fs::write(&f, text).unwrap();
    f
}

#[test]
fn a_thousand_run_sweep_and_its_two_merged_shards_agree() {
    let dir = scratch_dir("sweep");
    let file = sweep_file(&dir);
    let f = file.to_str().unwrap();
    let csv = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let t0 = std::time::Instant::now();
    let whole = eval(&["--sweep", f, "--out", &csv("whole.csv")]);
    let t_whole = t0.elapsed();
    eval(&["--sweep", f, "--shard", "0/2", "--out", &csv("a.csv")]);
    eval(&["--sweep", f, "--shard", "1/2", "--out", &csv("b.csv")]);
    let merged = eval(&[
        "--merge",
        &csv("a.csv"),
        &csv("b.csv"),
        "--out",
        &csv("merged.csv"),
    ]);
    eprintln!("1 002 runs in {:.1} s\n{whole}", t_whole.as_secs_f64());

    // The summary: every controller, every run, nothing diverged on this campaign.
    for c in ["fwnn-smo", "fwnn", "asmc"] {
        assert!(
            whole.contains(&format!("| {c} | 334 | 0 |")),
            "{c}: 334 runs, 0 diverged:\n{whole}"
        );
    }
    let table = |s: &str| s.lines().skip(1).collect::<Vec<_>>().join("\n");
    assert_eq!(
        table(&merged),
        table(&whole),
        "merged summary = unsharded summary"
    );

    let (w, m) = (
        rows_without_wall(&dir.join("whole.csv")),
        rows_without_wall(&dir.join("merged.csv")),
    );
    assert_eq!(w.len(), 1 + 1002, "header + one row per run");
    assert_eq!(m, w, "merged rows = unsharded rows, bit for bit");
    let (a, b) = (
        rows_without_wall(&dir.join("a.csv")),
        rows_without_wall(&dir.join("b.csv")),
    );
    assert_eq!((a.len(), b.len()), (1 + 501, 1 + 501), "two halves");

    // A shard merged twice is refused, not counted twice.
    let twice = Command::new(env!("CARGO_BIN_EXE_wmr-eval"))
        .args(["--merge", &csv("a.csv"), &csv("a.csv")])
        .output()
        .unwrap();
    assert!(!twice.status.success());
    assert!(String::from_utf8_lossy(&twice.stderr).contains("more than one file"));
    let _ = std::fs::remove_dir_all(&dir);
}
