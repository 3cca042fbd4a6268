//! The `simulate` example runs and prints its summary line.

use std::path::PathBuf;
use std::process::Command;

/// The example binary cargo built next to this test (`cargo test` builds every example).
fn example(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target directory");
    dir.join("examples")
        .join(format!("{name}{}", std::env::consts::EXE_SUFFIX))
}

#[test]
fn simulate_example_prints_its_summary() {
    let path = example("simulate");
    assert!(
        path.exists(),
        "{} was not built; run through `cargo test`",
        path.display()
    );
    let out = Command::new(&path).output().expect("run the example");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("simulate: ok, steps/s pendulum="),
        "last line: {last}"
    );
    assert!(last.contains(" cartpole="), "last line: {last}");
    assert!(stdout.contains("system        pendulum") && stdout.contains("system        cartpole"));
    assert!(stdout.contains("return/ep     swing-up"), "{stdout}");
}
