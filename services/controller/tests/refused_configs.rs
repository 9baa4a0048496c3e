//! A configuration file is refused, with the file and the key named, when it has an unknown
//! key, a bad value, a `dt` of its own or no torque limit.

use wmr_controller::config::ServiceConfig;

#[test]
fn unknown_keys_and_bad_values_are_refused_with_the_file_name() {
    let dir = std::env::temp_dir().join(format!("wmr-config-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[service]\nrobts = [\"r1\"]\n").unwrap();
    let e = ServiceConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.toml") && e.contains("robts"), "{e}");
    std::fs::write(&bad, "[service]\nrobots = [\"a/b\"]\n").unwrap();
    let e = ServiceConfig::load(&bad).unwrap_err().to_string();
    assert!(e.contains("a/b"), "{e}");
    let limit = "[controller]\ntorque_limit = 2.0\n";
    std::fs::write(&bad, format!("[service]\nwatchdog_periods = 0\n{limit}")).unwrap();
    assert!(ServiceConfig::load(&bad).is_err());
    // One source of truth for the period: `[controller] dt` is refused, naming the key to use.
    std::fs::write(&bad, format!("{limit}dt = 0.002\n")).unwrap();
    let e = ServiceConfig::load(&bad).unwrap_err().to_string();
    assert!(
        e.contains("service.control_period_s") && e.contains("`dt`"),
        "{e}"
    );
    std::fs::write(
        &bad,
        format!("[service]\ncontrol_period_s = 0.005\n{limit}"),
    )
    .unwrap();
    let c = ServiceConfig::load(&bad).unwrap();
    assert_eq!(c.controller.dt, 0.005);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_config_without_a_torque_limit_is_refused_in_one_line() {
    let dir = std::env::temp_dir().join(format!("wmr-config-limit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("no-limit.toml");
    std::fs::write(
        &f,
        "[service]\nrobots = [\"r1\"]\n[controller]\nkind = \"asmc\"\n",
    )
    .unwrap();
    let e = ServiceConfig::load(&f).unwrap_err().to_string();
    assert!(
        e.contains("controller.torque_limit") && e.contains("no-limit.toml"),
        "{e}"
    );
    assert!(!e.contains('\n'), "one line: {e}");
    // The binary refuses to start with it, and without any --config.
    let bin = env!("CARGO_BIN_EXE_wmr-controller");
    for args in [vec!["--config", f.to_str().unwrap()], vec![]] {
        let out = std::process::Command::new(bin)
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} started");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            args.is_empty() || err.contains("controller.torque_limit"),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
