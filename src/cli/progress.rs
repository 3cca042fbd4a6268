//! The progress bar of a run on a terminal.

use rfx_core::explore::{Event, ExplorerConfig};
use rfx_lab::report::episode_line;

/// A bar over `total` steps with `label` before it, on stderr (hidden when stderr is not a
/// terminal).
fn steps_bar(total: u64, label: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix}{elapsed_precise} [{bar:30}] {pos}/{len} steps, eta {eta} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    if !label.is_empty() {
        bar.set_prefix(format!("{label}: "));
    }
    bar
}

/// A line above the bar, or on stderr when the bar is hidden (so logs keep it).
fn print_line(bar: &indicatif::ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

/// A progress bar on stderr for a run (hidden when stderr is not a terminal) with one line
/// per episode above it.
pub struct Progress {
    bar: indicatif::ProgressBar,
    steps: u64,
}

impl Progress {
    /// A bar over the run's `episodes × steps` steps; a product past `u64::MAX` is an error
    /// (a saturated total would show a wrong length).
    pub fn new(config: &ExplorerConfig) -> rfx_core::Result<Self> {
        Self::labelled(config, "")
    }

    /// [`Progress::new`] with `label` before the bar and every episode line (`compare`'s
    /// `opax seed 1`, which tells its runs apart).
    pub fn labelled(config: &ExplorerConfig, label: &str) -> rfx_core::Result<Self> {
        let total = (config.episodes as u64)
            .checked_mul(config.steps as u64)
            .ok_or_else(|| {
                rfx_core::Error::invalid(
                    "episodes × steps",
                    format!("{} × {}", config.episodes, config.steps),
                    format!("a product of at most {} steps", u64::MAX),
                )
            })?;
        let bar = steps_bar(total, label);
        Ok(Progress {
            bar,
            steps: config.steps as u64,
        })
    }

    /// Advances the bar; prints a line at each episode's end. Positions stay within the
    /// total checked in [`Progress::new`], so they cannot overflow.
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
                print_line(
                    &self.bar,
                    format!("{}{}", self.bar.prefix(), episode_line(m)),
                );
            }
            Event::Fitted { .. } => {}
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// A progress bar over the training steps of `rfx rl train` (hidden when stderr is not a
/// terminal), with a line per report period above it.
pub struct RlProgress {
    bar: indicatif::ProgressBar,
    every: u64,
    next: u64,
}

impl RlProgress {
    /// A bar over `steps` agent steps; a line is printed every `every` steps.
    pub fn new(steps: u64, label: &str) -> Self {
        let bar = steps_bar(steps, label);
        let every = (steps / 10).max(1);
        RlProgress {
            bar,
            every,
            next: every,
        }
    }

    /// Shows one iteration: the agent's (or protagonist's) steps move the bar; the adversary's
    /// return goes in the message.
    pub fn show(&mut self, it: &rfx_core::record::message::RlIteration) {
        let ret = it
            .mean_return
            .map_or_else(|| "-".to_string(), |r| format!("{r:.1}"));
        if it.learner == "adversary" {
            self.bar.set_message(format!("adversary return {ret}"));
            return;
        }
        self.bar
            .set_position(it.steps.min(self.bar.length().unwrap_or(u64::MAX)));
        self.bar.set_message(format!("return {ret}"));
        if it.steps >= self.next {
            self.next = it.steps + self.every;
            let line = format!(
                "{}steps {:>8}  return {:>8}  loss {:>9.4}  value {:>9.4}  entropy {:.3}  kl {:.4}{}",
                self.bar.prefix(),
                it.steps,
                ret,
                it.loss,
                it.value_loss,
                it.entropy,
                it.kl,
                if it.regularizer > 0.0 {
                    format!("  regulariser {:.4}", it.regularizer)
                } else {
                    String::new()
                }
            );
            print_line(&self.bar, line);
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_total_is_the_exact_product_or_an_error() {
        let config = ExplorerConfig {
            episodes: 3,
            steps: 7,
            ..Default::default()
        };
        let progress = Progress::new(&config).unwrap();
        assert_eq!(progress.bar.length(), Some(21));
        // Saturating, this showed a total of u64::MAX steps.
        let huge = ExplorerConfig {
            episodes: usize::MAX,
            steps: 2,
            ..Default::default()
        };
        let err = Progress::new(&huge).err().unwrap().to_string();
        assert!(err.contains("episodes × steps"), "{err}");
    }
}
