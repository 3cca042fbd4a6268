//! The SA-PPO protocol as one comparison: every algorithm trained with every seed (A-PPO
//! once per ε, black-box A-PPO once per ε and training p_attack), each agent attacked by
//! every attack, the strongest attack per agent taken, and medians over seeds reported.

use std::fmt::Write as _;
use std::path::Path;

use rfx_rl::attack::AttackKind;

use super::{Algorithm, AttackRow, RlConfig, RlEnv, run::train_attacked};
use crate::error::Result;
use crate::session::LogTarget;
use crate::stats::median;

/// Every row of a comparison and its medians.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CompareReport {
    /// The settings (algorithm, seed, ε and p_attack vary per run).
    pub config: RlConfig,
    /// One row per agent and attack (the unattacked one has ε 0 and attack `none`).
    pub rows: Vec<AttackRow>,
    /// Medians over seeds, one per algorithm, training setting and ε.
    pub summaries: Vec<Summary>,
    /// Wall-clock seconds of each training run with its attacks, in run order.
    pub seconds: Vec<f64>,
}

/// The medians over seeds of one algorithm and training setting, at one ε.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// The environment.
    pub env: RlEnv,
    /// The algorithm.
    pub algorithm: Algorithm,
    /// Its variant ([`RlConfig::variant`]).
    pub variant: String,
    /// The radius it trained at (0 for the algorithms that do not).
    pub train_epsilon: f64,
    /// Black-box A-PPO's training p_attack (1 for the others).
    pub train_p_attack: f64,
    /// The attacks' radius.
    pub epsilon: f64,
    /// Seeds.
    pub seeds: usize,
    /// Median unattacked return.
    pub nominal: f64,
    /// Median over seeds of each agent's lowest return under any attack.
    pub strongest: f64,
    /// `strongest / nominal`.
    pub kept: f64,
    /// The median return under each attack.
    pub per_attack: Vec<(AttackKind, f64)>,
}

/// What tells agents' settings apart: the rows of one key and one attack radius are
/// summarised together, over seeds.
type GroupKey<'a> = (RlEnv, Algorithm, &'a str, f64, f64);

fn group_key(r: &AttackRow) -> GroupKey<'_> {
    (
        r.env,
        r.algorithm,
        r.variant.as_str(),
        r.train_epsilon,
        r.train_p_attack,
    )
}

/// Groups `rows` into [`Summary`]s: per environment, algorithm, variant, training ε and
/// p_attack, and attack radius.
pub fn summarize(rows: &[AttackRow]) -> Vec<Summary> {
    let same_agent =
        |a: &AttackRow, b: &AttackRow| group_key(a) == group_key(b) && a.seed == b.seed;
    let mut keys: Vec<(GroupKey<'_>, f64)> = Vec::new();
    for r in rows.iter().filter(|r| r.attack != AttackKind::None) {
        let k = (group_key(r), r.epsilon);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(key, epsilon)| {
            let (env, algorithm, variant, te, tp) = key;
            let attacked: Vec<&AttackRow> = rows
                .iter()
                .filter(|r| {
                    group_key(r) == key && r.epsilon == epsilon && r.attack != AttackKind::None
                })
                .collect();
            let mut seeds: Vec<u64> = attacked.iter().map(|r| r.seed).collect();
            seeds.dedup();
            let mut nominal = Vec::new();
            let mut strongest = Vec::new();
            for &seed in &seeds {
                let of_seed: Vec<&&AttackRow> =
                    attacked.iter().filter(|r| r.seed == seed).collect();
                if let Some(first) = of_seed.first()
                    && let Some(n) = rows
                        .iter()
                        .find(|r| r.attack == AttackKind::None && same_agent(r, first))
                {
                    nominal.push(n.mean);
                }
                strongest.push(of_seed.iter().map(|r| r.mean).fold(f64::INFINITY, f64::min));
            }
            let mut kinds: Vec<AttackKind> = attacked.iter().map(|r| r.attack).collect();
            kinds.dedup();
            let kinds = AttackKind::ALL
                .iter()
                .copied()
                .filter(|k| kinds.contains(k))
                .collect::<Vec<_>>();
            let per_attack = kinds
                .iter()
                .map(|&k| {
                    let v: Vec<f64> = attacked
                        .iter()
                        .filter(|r| r.attack == k)
                        .map(|r| r.mean)
                        .collect();
                    (k, median(&v))
                })
                .collect();
            let nominal = median(&nominal);
            let strongest = median(&strongest);
            Summary {
                env,
                algorithm,
                variant: variant.to_string(),
                train_epsilon: te,
                train_p_attack: tp,
                epsilon,
                seeds: seeds.len(),
                nominal,
                strongest,
                kept: strongest / nominal,
                per_attack,
            }
        })
        .collect()
}

/// Trains and attacks every (algorithm, seed) of the protocol; `progress` receives a line
/// per finished agent with every row so far (a front end rewrites its output with them, so
/// that a study stopped part-way keeps every finished agent), and `check` runs at every iteration (its error, a Ctrl-C say, stops
/// the comparison; the run in progress finishes its log with it). With `log_dir`, each training run writes a dated MCAP log there with
/// its iterations and its attacked and unattacked returns.
pub fn compare(
    config: &RlConfig,
    algorithms: &[Algorithm],
    seeds: std::ops::Range<u64>,
    p_attacks: &[f64],
    log_dir: Option<&Path>,
    mut progress: impl FnMut(&str, &[AttackRow]) -> Result<()>,
    check: impl Fn() -> rfx_core::Result<()>,
) -> Result<CompareReport> {
    config.validate()?;
    if algorithms.is_empty() || seeds.is_empty() {
        return Err(rfx_core::Error::invalid(
            "rl compare algorithms/seeds",
            format!(
                "{}/{}",
                algorithms.len(),
                seeds.end.saturating_sub(seeds.start)
            ),
            "at least one of each",
        )
        .into());
    }
    if let Some(p) = p_attacks.iter().find(|p| !(0.0..=1.0).contains(*p)) {
        return Err(
            rfx_core::Error::invalid("rl compare p_attack", p, "probabilities in [0, 1]").into(),
        );
    }
    let mut runs: Vec<RlConfig> = Vec::new();
    for &algorithm in algorithms {
        for seed in seeds.clone() {
            let base = RlConfig {
                algorithm,
                seed,
                ..config.clone()
            };
            match algorithm {
                Algorithm::APpo => {
                    for &epsilon in &config.evaluation.epsilons {
                        runs.push(RlConfig {
                            epsilon,
                            ..base.clone()
                        });
                    }
                }
                Algorithm::APpoBlackBox | Algorithm::APpoBlackBoxSa => {
                    let ps = if p_attacks.is_empty() {
                        vec![config.alternation.p_attack]
                    } else {
                        p_attacks.to_vec()
                    };
                    for &epsilon in &config.evaluation.epsilons {
                        for &p in &ps {
                            let mut c = RlConfig {
                                epsilon,
                                ..base.clone()
                            };
                            c.alternation.p_attack = p;
                            runs.push(c);
                        }
                    }
                }
                _ => runs.push(base),
            }
        }
    }
    // Every run's settings are checked before the first one trains.
    for r in &runs {
        r.validate()?;
    }
    let target = log_dir.map(LogTarget::dated);
    let mut rows = Vec::new();
    let mut seconds = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let epsilons = if run.algorithm.trains_at_epsilon() {
            vec![run.epsilon]
        } else {
            config.evaluation.epsilons.clone()
        };
        let (trained, attacked) =
            train_attacked(run, target.as_ref(), &epsilons, |_| check(), |_| check())?;
        let strongest = attacked
            .iter()
            .map(|r| r.mean)
            .fold(f64::INFINITY, f64::min);
        let line = format!(
            "[{}/{}] {} seed {}{}: nominal {:.1}, strongest attack {:.1} ({:.0} s)",
            i + 1,
            runs.len(),
            run.algorithm,
            run.seed,
            if run.algorithm.trains_at_epsilon() {
                format!(
                    " (trained at ε {}, p_attack {})",
                    run.epsilon, run.alternation.p_attack
                )
            } else {
                String::new()
            },
            trained.nominal.mean,
            strongest,
            trained.seconds,
        );
        seconds.push(trained.seconds);
        rows.push(trained.nominal);
        rows.extend(
            attacked
                .into_iter()
                .filter(|r| r.attack != AttackKind::None),
        );
        progress(&line, &rows)?;
    }
    let summaries = summarize(&rows);
    Ok(CompareReport {
        config: config.clone(),
        rows,
        summaries,
        seconds,
    })
}

impl CompareReport {
    /// The medians as a text table.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let kinds: Vec<AttackKind> = AttackKind::ALL
            .iter()
            .copied()
            .filter(|k| {
                self.summaries
                    .iter()
                    .any(|s| s.per_attack.iter().any(|(a, _)| a == k))
            })
            .collect();
        let width = self
            .summaries
            .iter()
            .map(|s| display_variant(&s.variant).chars().count())
            .max()
            .unwrap_or(0)
            .max("variant".len());
        let _ = write!(
            out,
            "{:<19} {:<11} {:<width$} {:>8} {:>8} {:>6} {:>5} {:>9}",
            "env", "algorithm", "variant", "train ε", "train p", "ε", "seeds", "nominal"
        );
        for k in &kinds {
            let _ = write!(out, " {:>10}", k.name());
        }
        let _ = writeln!(out, " {:>9} {:>6}", "strongest", "kept");
        for s in &self.summaries {
            let _ = write!(
                out,
                "{:<19} {:<11} {:<width$} {:>8} {:>8} {:>6} {:>5} {:>9.1}",
                s.env.name(),
                s.algorithm.name(),
                display_variant(&s.variant),
                s.train_epsilon,
                s.train_p_attack,
                s.epsilon,
                s.seeds,
                s.nominal
            );
            for k in &kinds {
                match s.per_attack.iter().find(|(a, _)| a == k) {
                    Some((_, v)) => {
                        let _ = write!(out, " {v:>10.1}");
                    }
                    None => {
                        let _ = write!(out, " {:>10}", "-");
                    }
                }
            }
            let _ = writeln!(out, " {:>9.1} {:>5.0}%", s.strongest, 100.0 * s.kept);
        }
        out
    }

    /// Every row as CSV (the per-episode returns joined by `;`).
    pub fn csv(&self) -> String {
        rows_csv(&self.rows)
    }
}

/// A row's variant in the table: `?` for the rows of CSVs written before the column.
fn display_variant(v: &str) -> &str {
    if v.is_empty() { "?" } else { v }
}

/// The header of [`rows_csv`].
const ROWS_HEADER: &str = "env,algorithm,variant,seed,train_epsilon,train_p_attack,epsilon,attack,p_attack,mean,std,returns";

/// The header before the `variant` column, still read (its rows' variant is empty).
const ROWS_HEADER_V1: &str =
    "env,algorithm,seed,train_epsilon,train_p_attack,epsilon,attack,p_attack,mean,std,returns";

/// Attack rows as CSV.
pub fn rows_csv(rows: &[AttackRow]) -> String {
    let mut out = format!("{ROWS_HEADER}\n");
    for r in rows {
        let returns: Vec<String> = r.returns.iter().map(|x| x.to_string()).collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            r.env,
            r.algorithm,
            r.variant,
            r.seed,
            r.train_epsilon,
            r.train_p_attack,
            r.epsilon,
            r.attack,
            r.p_attack,
            r.mean,
            r.std,
            returns.join(";")
        );
    }
    out
}

/// The rows of [`rows_csv`] read back (`rfx rl summarize`): several studies' CSVs can be
/// summarised together. A malformed row is an error naming its line.
pub fn read_rows_csv(text: &str, source: &str) -> Result<Vec<AttackRow>> {
    let bad =
        |line: usize, what: String| crate::Error::Config(format!("{source}: line {line}: {what}"));
    let mut lines = text.lines().enumerate();
    let with_variant = match lines.next() {
        Some((_, header)) if header.trim() == ROWS_HEADER => true,
        Some((_, header)) if header.trim() == ROWS_HEADER_V1 => false,
        other => {
            return Err(bad(
                1,
                format!(
                    "header {:?}; expected `{ROWS_HEADER}` (a CSV of `rfx rl compare` or `rfx rl attack`)",
                    other.map(|(_, h)| h)
                ),
            ));
        }
    };
    let fields = if with_variant { 12 } else { 11 };
    let mut rows = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let mut f: Vec<&str> = line.split(',').collect();
        if f.len() != fields {
            return Err(bad(n, format!("{} fields; expected {fields}", f.len())));
        }
        let variant = if with_variant { f.remove(2) } else { "" };
        let num = |k: usize| -> Result<f64> {
            f[k].parse::<f64>().map_err(|e| {
                // Counted in the line as written, variant column included.
                let column = k + 1 + usize::from(with_variant && k >= 2);
                bad(n, format!("field {column} = {:?}: {e}", f[k]))
            })
        };
        let parse_err = |e: rfx_core::Error| bad(n, e.to_string());
        let returns = if f[10].is_empty() {
            Vec::new()
        } else {
            f[10]
                .split(';')
                .map(|x| {
                    x.parse::<f64>()
                        .map_err(|e| bad(n, format!("return {x:?}: {e}")))
                })
                .collect::<Result<_>>()?
        };
        rows.push(AttackRow {
            env: f[0].parse().map_err(parse_err)?,
            algorithm: f[1].parse().map_err(parse_err)?,
            variant: variant.to_string(),
            seed: f[2]
                .parse()
                .map_err(|e| bad(n, format!("seed {:?}: {e}", f[2])))?,
            train_epsilon: num(3)?,
            train_p_attack: num(4)?,
            epsilon: num(5)?,
            attack: f[6].parse().map_err(parse_err)?,
            p_attack: num(7)?,
            mean: num(8)?,
            std: num(9)?,
            returns,
        });
    }
    Ok(rows)
}

/// The medians of `rows` as the text table `rfx rl compare` prints.
pub fn summary_table(rows: &[AttackRow]) -> String {
    CompareReport {
        config: RlConfig::default(),
        rows: rows.to_vec(),
        summaries: summarize(rows),
        seconds: Vec::new(),
    }
    .table()
}
