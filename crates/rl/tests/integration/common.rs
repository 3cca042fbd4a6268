//! Helpers shared by the rfx-rl integration tests.

/// Runs `f` on a pool of `threads` threads, for the determinism checks.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}
