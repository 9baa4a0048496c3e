//! The README's first command: `wmr-demo` runs the controllers the paper compares across two
//! processes, prints the result table and exits 0.

use std::process::Command;

use wmr_tests::bin;

#[test]
fn the_demo_prints_the_table_and_exits_zero() {
    let out = Command::new(bin("wmr-demo"))
        .output()
        .expect("run wmr-demo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "wmr-demo failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for controller in ["fwnn-smo", "fwnn", "asmc"] {
        assert!(
            stdout
                .lines()
                .any(|l| l.starts_with(&format!("| {controller} | false |"))),
            "no row for {controller}:\n{stdout}"
        );
    }
    assert!(
        stdout.contains("3 runs completed, every process stopped cleanly"),
        "{stdout}"
    );
}
