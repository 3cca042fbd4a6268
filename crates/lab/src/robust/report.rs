//! One typed report per robustness experiment: every result, and the views of it (Markdown
//! tables of means over seeds, CSV rows of every value, JSON of every result).

use rfx_core::plan::RobustStrategy;
use rfx_rl::robust::{SearchMethod, SweepPoint, WorstCase};

use super::model::ModelRun;
use super::train::{NoiseTable, Trained};
use super::{Experiment, RobustConfig, Training};
use crate::error::{Error, Result};
use crate::report::{csv_text, markdown_table};

/// What [`super::run`] produced, per experiment.
#[derive(Debug, Clone, PartialEq)]
pub enum Report {
    /// The φ tables.
    Noise(NoiseReport),
    /// The parameter sweeps.
    Sweep(SweepReport),
    /// Average against worst case.
    Adversary(AdversaryReport),
    /// RH-UCRL and its baselines on a learned model.
    Model(ModelReport),
}

/// The observation-noise experiment: one φ table per method and seed.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseReport {
    /// The settings.
    pub config: RobustConfig,
    /// The methods, in the order run.
    pub methods: Vec<SearchMethod>,
    /// Seeds per method.
    pub seeds: usize,
    /// Method-major: every seed of the first method, then the next.
    pub tables: Vec<NoiseTable>,
}

/// One policy's sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepRun {
    /// Return at each scale of the config.
    pub points: Vec<SweepPoint>,
    /// The policy.
    pub trained: Trained,
}

/// The parameter-sweep experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepReport {
    /// The settings.
    pub config: RobustConfig,
    /// The methods, in the order run.
    pub methods: Vec<SearchMethod>,
    /// Seeds per method.
    pub seeds: usize,
    /// Method-major.
    pub runs: Vec<SweepRun>,
}

/// One policy against its searched adversary.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdversaryRun {
    /// The policy.
    pub trained: Trained,
    /// Its average and worst-case return.
    pub worst_case: WorstCase,
}

/// The average-against-worst-case experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct AdversaryReport {
    /// The settings.
    pub config: RobustConfig,
    /// The methods, in the order run.
    pub methods: Vec<SearchMethod>,
    /// Seeds per method.
    pub seeds: usize,
    /// Method-major.
    pub runs: Vec<AdversaryRun>,
}

/// The `model` experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelReport {
    /// The settings.
    pub config: RobustConfig,
    /// The methods, in the order run.
    pub methods: Vec<SearchMethod>,
    /// Seeds.
    pub seeds: usize,
    /// Seed-major, then method, then strategy.
    pub runs: Vec<ModelRun>,
}

impl Report {
    /// The experiment reported.
    pub fn experiment(&self) -> Experiment {
        match self {
            Report::Noise(_) => Experiment::Noise,
            Report::Sweep(_) => Experiment::Sweep,
            Report::Adversary(_) => Experiment::Adversary,
            Report::Model(_) => Experiment::Model,
        }
    }

    /// Markdown tables (means over seeds).
    pub fn markdown(&self) -> String {
        match self {
            Report::Noise(r) => r.markdown(),
            Report::Sweep(r) => r.markdown(),
            Report::Adversary(r) => r.markdown(),
            Report::Model(r) => r.markdown(),
        }
    }

    /// One row per measured value.
    pub fn csv(&self) -> Result<String> {
        let (header, rows) = match self {
            Report::Noise(r) => r.rows(),
            Report::Sweep(r) => r.rows(),
            Report::Adversary(r) => r.rows(),
            Report::Model(r) => r.rows(),
        };
        csv_text(header, rows)
    }

    /// Every result as JSON (an array, one element per method and seed, or per strategy
    /// in the `model` experiment).
    pub fn json(&self) -> Result<String> {
        let text = match self {
            Report::Noise(r) => serde_json::to_string_pretty(&r.tables),
            Report::Sweep(r) => serde_json::to_string_pretty(&r.runs),
            Report::Adversary(r) => serde_json::to_string_pretty(&r.runs),
            Report::Model(r) => serde_json::to_string_pretty(&r.runs),
        };
        text.map_err(|e| Error::Config(e.to_string()))
    }
}

type Rows = (&'static [&'static str], Vec<Vec<String>>);

/// Mean and sample standard deviation (0 for one value).
pub(crate) fn mean_sd(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let m = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0).max(1.0);
    (m, var.sqrt())
}

fn training_name(t: &Training) -> &'static str {
    match t {
        Training::Nominal => "nominal",
        Training::Randomised { .. } => "randomised",
        Training::Epopt { .. } => "epopt",
    }
}

impl NoiseReport {
    fn average(
        &self,
        of: &[&NoiseTable],
        pick: impl Fn(&NoiseTable) -> &Vec<Vec<f64>>,
    ) -> Vec<(String, Vec<f64>)> {
        let levels = &self.config.noise_levels;
        let n = levels.len();
        (0..n)
            .map(|i| {
                let row: Vec<f64> = (0..n)
                    .map(|j| mean_sd(&of.iter().map(|t| pick(t)[i][j]).collect::<Vec<_>>()).0)
                    .collect();
                (format!("test {}", levels[i]), row)
            })
            .collect()
    }

    /// The φ table over every method and seed, then per method φ and the mean return.
    pub fn markdown(&self) -> String {
        let levels: Vec<String> = self
            .config
            .noise_levels
            .iter()
            .map(|b| format!("{b}"))
            .collect();
        let all: Vec<&NoiseTable> = self.tables.iter().collect();
        let mut out = format!(
            "φ (rows: test noise, columns: training noise), mean over {} methods × {} seeds\n\n",
            self.methods.len(),
            self.seeds
        );
        out.push_str(&markdown_table(
            "φ",
            &levels,
            &self.average(&all, |t| &t.phi),
            2,
        ));
        for &m in &self.methods {
            let of: Vec<&NoiseTable> = self.tables.iter().filter(|t| t.method == m).collect();
            out.push_str(&format!(
                "\n{m}: φ, and mean return, over {} seeds\n\n",
                self.seeds
            ));
            out.push_str(&markdown_table(
                "φ",
                &levels,
                &self.average(&of, |t| &t.phi),
                2,
            ));
            out.push('\n');
            out.push_str(&markdown_table(
                "return",
                &levels,
                &self.average(&of, |t| &t.returns),
                1,
            ));
        }
        out
    }

    fn rows(&self) -> Rows {
        let mut rows = Vec::new();
        for t in &self.tables {
            for (i, test) in t.levels.iter().enumerate() {
                for (j, train) in t.levels.iter().enumerate() {
                    rows.push(vec![
                        t.method.to_string(),
                        t.seed.to_string(),
                        test.to_string(),
                        train.to_string(),
                        t.returns[i][j].to_string(),
                        t.phi[i][j].to_string(),
                    ]);
                }
            }
        }
        (
            &[
                "method",
                "seed",
                "test_noise",
                "train_noise",
                "return",
                "phi",
            ],
            rows,
        )
    }
}

impl SweepReport {
    /// Mean return per scale (rows) and method (columns).
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let columns: Vec<String> = self.methods.iter().map(|m| m.to_string()).collect();
        let rows: Vec<(String, Vec<f64>)> = c
            .scales
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let row = self
                    .methods
                    .iter()
                    .map(|&m| {
                        let at: Vec<f64> = self
                            .runs
                            .iter()
                            .filter(|r| r.trained.method == m)
                            .map(|r| r.points[k].mean)
                            .collect();
                        mean_sd(&at).0
                    })
                    .collect();
                (format!("×{s}"), row)
            })
            .collect();
        let mut out = format!(
            "Mean return as the pole's {:?} is scaled (training: {:?}), mean over {} seeds\n\n",
            c.parameter, c.training, self.seeds
        );
        out.push_str(&markdown_table("scale", &columns, &rows, 1));
        out
    }

    fn rows(&self) -> Rows {
        let training = training_name(&self.config.training);
        let mut rows = Vec::new();
        for r in &self.runs {
            for p in &r.points {
                rows.push(vec![
                    r.trained.method.to_string(),
                    r.trained.seed.to_string(),
                    training.to_string(),
                    format!("{:?}", self.config.parameter),
                    p.scale.to_string(),
                    p.mean.to_string(),
                    p.std.to_string(),
                ]);
            }
        }
        let header = &[
            "method",
            "seed",
            "training",
            "parameter",
            "scale",
            "mean_return",
            "std_return",
        ];
        (header, rows)
    }
}

impl AdversaryReport {
    /// Average and worst case per method, mean ± sd over seeds.
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let rows: Vec<(String, Vec<f64>)> = self
            .methods
            .iter()
            .map(|&m| {
                let of = || self.runs.iter().filter(move |r| r.trained.method == m);
                let avg: Vec<f64> = of().map(|r| r.worst_case.average).collect();
                let worst: Vec<f64> = of().map(|r| r.worst_case.worst).collect();
                let (a, sa) = mean_sd(&avg);
                let (w, sw) = mean_sd(&worst);
                (m.to_string(), vec![a, sa, w, sw])
            })
            .collect();
        let mut out = format!(
            "Average against worst-case return (adversary force ≤ {} N, training: {:?}), {} seeds\n\n",
            c.adversary_bound, c.training, self.seeds
        );
        let columns = ["average", "± sd", "worst case", "± sd"].map(String::from);
        out.push_str(&markdown_table("method", &columns, &rows, 1));
        out
    }

    fn rows(&self) -> Rows {
        let training = training_name(&self.config.training);
        let rows = self
            .runs
            .iter()
            .map(|r| {
                vec![
                    r.trained.method.to_string(),
                    r.trained.seed.to_string(),
                    training.to_string(),
                    self.config.adversary_bound.to_string(),
                    r.worst_case.average.to_string(),
                    r.worst_case.worst.to_string(),
                ]
            })
            .collect();
        let header = &[
            "method",
            "seed",
            "training",
            "adversary_bound",
            "average_return",
            "worst_case_return",
        ];
        (header, rows)
    }
}

impl ModelReport {
    fn of(&self, s: RobustStrategy) -> impl Iterator<Item = &ModelRun> {
        self.runs.iter().filter(move |r| r.strategy == s)
    }

    /// Per strategy: model value, average, worst case; then the sweep per strategy.
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let strategies = &c.model.strategies;
        let rows: Vec<(String, Vec<f64>)> = strategies
            .iter()
            .map(|&s| {
                let value: Vec<f64> = self.of(s).map(|r| r.policy.value).collect();
                let avg: Vec<f64> = self.of(s).map(|r| r.worst_case.average).collect();
                let worst: Vec<f64> = self.of(s).map(|r| r.worst_case.worst).collect();
                let min = worst.iter().copied().fold(f64::INFINITY, f64::min);
                (
                    s.to_string(),
                    vec![
                        mean_sd(&value).0,
                        mean_sd(&avg).0,
                        mean_sd(&worst).0,
                        mean_sd(&worst).1,
                        min,
                    ],
                )
            })
            .collect();
        let mut out = format!(
            "Policies searched on a learned model of the cart-pole pushed by up to {} N, judged on the true one; mean over {} methods × {} seeds\n\n",
            c.model.bound,
            self.methods.len(),
            self.seeds
        );
        let columns = [
            "model value",
            "average",
            "worst case",
            "± sd",
            "lowest worst case",
        ]
        .map(String::from);
        out.push_str(&markdown_table("strategy", &columns, &rows, 1));
        let sweep_rows: Vec<(String, Vec<f64>)> = c
            .scales
            .iter()
            .enumerate()
            .map(|(k, scale)| {
                let row = strategies
                    .iter()
                    .map(|&s| mean_sd(&self.of(s).map(|r| r.sweep[k].mean).collect::<Vec<_>>()).0)
                    .collect();
                (format!("×{scale}"), row)
            })
            .collect();
        out.push_str(&format!(
            "\nMean return without disturbance as the pole's {:?} is scaled\n\n",
            c.parameter
        ));
        let columns: Vec<String> = strategies.iter().map(|s| s.to_string()).collect();
        out.push_str(&markdown_table("scale", &columns, &sweep_rows, 1));
        out
    }

    fn rows(&self) -> Rows {
        let mut rows = Vec::new();
        for r in &self.runs {
            let row = |measure: &str, scale: f64, value: f64| {
                vec![
                    r.method.to_string(),
                    r.seed.to_string(),
                    r.strategy.to_string(),
                    measure.to_string(),
                    scale.to_string(),
                    value.to_string(),
                ]
            };
            rows.push(row("model_value", 1.0, r.policy.value));
            rows.push(row("average", 1.0, r.worst_case.average));
            rows.push(row("worst_case", 1.0, r.worst_case.worst));
            for p in &r.sweep {
                rows.push(row("sweep", p.scale, p.mean));
            }
        }
        (
            &["method", "seed", "strategy", "measure", "scale", "value"],
            rows,
        )
    }
}
