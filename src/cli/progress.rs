//! The progress bar of a run on a terminal.

use rfx_core::explore::{Event, ExplorerConfig};
use rfx_lab::report::episode_line;

/// A progress bar on stderr for a run (hidden when stderr is not a terminal) with one line
/// per episode above it.
pub struct Progress {
    bar: indicatif::ProgressBar,
    steps: u64,
}

impl Progress {
    /// A bar over the run's `episodes × steps` steps.
    pub fn new(config: &ExplorerConfig) -> Self {
        let total = (config.episodes as u64).saturating_mul(config.steps as u64);
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {pos}/{len} steps, eta {eta} {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Progress {
            bar,
            steps: config.steps as u64,
        }
    }

    /// Advances the bar; prints a line at each episode's end.
    pub fn show(&self, event: &Event<'_>) {
        match event {
            Event::Step { episode, step, .. } => self
                .bar
                .set_position(*episode as u64 * self.steps + *step as u64 + 1),
            Event::Episode(m) => {
                self.bar.set_position((m.episode as u64 + 1) * self.steps);
                if let Some((_, max, _)) = m.uncertainty.first() {
                    self.bar.set_message(format!("max σ {max:.4}"));
                }
                if self.bar.is_hidden() {
                    eprintln!("{}", episode_line(m));
                } else {
                    self.bar.println(episode_line(m));
                }
            }
            Event::Fitted { .. } => {}
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
