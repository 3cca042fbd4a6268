//! The crates' layering: imports run downwards only, and the Python wheel builds no CLI crates.

use std::path::{Path, PathBuf};

use crate::common::root;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn nothing_in_crates_imports_the_root_package() {
    let mut files = Vec::new();
    for krate in ["core", "rl", "sim", "lab", "py"] {
        let dir = root().join("crates").join(krate);
        rust_files(&dir.join("src"), &mut files);
        let manifest = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
        for line in manifest.lines() {
            let line = line.trim();
            assert!(
                !(line.starts_with("rfx ")
                    || line.starts_with("rfx=")
                    || line.contains("\"../..\"")),
                "crates/{krate}/Cargo.toml depends on the root package: {line}"
            );
        }
    }
    assert!(files.len() > 20, "found only {} sources", files.len());
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.trim_start();
            assert!(
                !(code.starts_with("use rfx::") || code.contains(" rfx::cli")),
                "{}:{}: imports the root package: {line}",
                file.display(),
                i + 1
            );
        }
    }
}

#[test]
fn the_python_module_builds_no_terminal_crates() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args([
            "tree", "-p", "rfx-py", "-e", "normal", "--prefix", "none", "--locked",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tree = String::from_utf8_lossy(&out.stdout);
    assert!(tree.contains("rfx-lab"), "{tree}");
    for name in ["clap", "indicatif", "console", "anstream", "crossterm"] {
        assert!(
            !tree.lines().any(|l| l.starts_with(&format!("{name} "))),
            "rfx-py builds {name}:\n{tree}"
        );
    }
}
