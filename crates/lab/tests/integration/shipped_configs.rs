//! Every shipped example configuration (`examples/configs`) loads: the robustness ones as
//! robustness settings, the `rl_` ones as `rfx rl` settings, the others as explorer settings. (Moved from the root package's
//! `tests/cli_explore.rs`; it runs the loaders, not the `rfx` binary.)

use crate::common::example_configs;

#[test]
fn every_shipped_config_loads() {
    let dir = example_configs();
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with("rl_") {
                rfx_lab::rl::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            } else if name.starts_with("robust_") {
                rfx_lab::robust::load(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
            } else {
                let base = rfx_core::explore::ExplorerConfig::default();
                rfx_lab::settings::explorer_file(&path, base)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
            }
            n += 1;
        }
    }
    assert!(n >= 7, "found {n} configs");
}
