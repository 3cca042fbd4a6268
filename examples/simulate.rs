//! Rolls every built-in system out under a random policy and prints a summary of each.
//!
//! `cargo run --release --example simulate`

use rfx::lab::simulate::{Policy, rollout};
use rfx::sim::EnvKind;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut rates = Vec::new();
    for env in EnvKind::ALL {
        let mut system = env.make()?;
        let summary = rollout(
            system.as_mut(),
            &env.tasks(),
            Policy::Random,
            20_000,
            200,
            0,
            |_| {},
        )?;
        println!("{summary}\n");
        rates.push(format!("{env}={:.0}", summary.steps_per_second()));
    }
    println!("simulate: ok, steps/s {}", rates.join(" "));
    Ok(())
}
