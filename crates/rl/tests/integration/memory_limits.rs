//! Policy-search sizes a user sets that this machine cannot hold are refused with
//! `Error::Memory` naming the setting, before anything is allocated.

use rfx_core::Error;
use rfx_rl::robust::{PolicyKind, SearchConfig, search_from};

/// The error's setting text; panics on any other outcome.
fn memory_setting<T>(result: rfx_core::Result<T>) -> String {
    match result {
        Err(Error::Memory { setting, .. }) => setting,
        Err(other) => panic!("expected a memory error, got: {other}"),
        Ok(_) => panic!("expected a memory error, got Ok"),
    }
}

#[test]
#[cfg_attr(
    not(target_os = "linux"),
    ignore = "needs the machine's memory from /proc/meminfo"
)]
fn policy_search_sizes_are_refused_before_the_search() {
    let config = SearchConfig {
        iterations: 1 << 50,
        ..Default::default()
    };
    let episode = |_: &[f64], _: u64| Ok(0.0);
    let setting = memory_setting(search_from(vec![0.0; 2], &episode, &config));
    assert!(setting.starts_with("search iterations"), "{setting}");
    let config = SearchConfig {
        population: 1 << 50,
        ..Default::default()
    };
    let setting = memory_setting(search_from(vec![0.0; 2], &episode, &config));
    assert!(
        setting.starts_with("search population × parameters"),
        "{setting}"
    );
    // A policy width whose parameter count overflows is an error, not a wrapped count.
    let setting = memory_setting(
        PolicyKind::Mlp {
            hidden: usize::MAX / 2,
        }
        .params(4, 1),
    );
    assert!(setting.contains("hidden units"), "{setting}");
}
