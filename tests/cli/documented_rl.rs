//! Every `rfx rl train` and `rfx rl compare` command of the results pages trains what the CSV
//! it writes says it trained. A `train` command's settings (its `--config` file and flags) are
//! resolved with `--print-config` and its `algorithm` compared with the `algorithm` column of
//! each `results/rl/*.csv` its block writes; a `compare` command's CSV may hold only the
//! algorithms its `--algorithms` names (a run stopped part-way holds fewer). A config file
//! that sets no algorithm, or a flag that names another, fails here.

use std::collections::BTreeSet;
use std::path::Path;

use crate::common::root;
use crate::docs_commands::{all_pages, sh_commands};

/// The commands of each ```sh block of `markdown`, in order.
fn sh_blocks(markdown: &str) -> Result<Vec<Vec<String>>, String> {
    let mut blocks: Vec<Vec<String>> = Vec::new();
    for command in sh_commands(markdown)? {
        if blocks.len() <= command.block {
            blocks.resize_with(command.block + 1, Vec::new);
        }
        blocks[command.block].push(command.text);
    }
    Ok(blocks)
}

/// The words of `line` after `rfx rl SUB`, up to the first shell operator, with shell
/// variables (`$s`) replaced by `0`.
fn rl_args(line: &str, sub: &str) -> Option<Vec<String>> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = words
        .windows(3)
        .position(|w| w[0].ends_with("rfx") && w[1] == "rl" && w[2] == sub)
        .or_else(|| {
            // `cargo run --release -- rl SUB`
            words
                .windows(3)
                .position(|w| w[0] == "--" && w[1] == "rl" && w[2] == sub)
        })?;
    let args = words[at + 3..]
        .iter()
        .take_while(|w| !matches!(**w, ";" | "&&" | "|" | ">" | "done"))
        .map(|w| {
            let w = w.trim_end_matches(';');
            match w.find('$') {
                Some(i) => format!("{}0", &w[..i]),
                None => w.to_string(),
            }
        })
        .collect();
    Some(args)
}

/// The value of `--flag` in `args`.
fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

/// `args` without the flags that are not settings: where outputs go, and `compare`'s runs.
fn settings_only(args: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut skip = false;
    for a in args {
        if skip {
            skip = false;
            continue;
        }
        match a.as_str() {
            "--out" | "--log" | "--attack-epsilons" | "--algorithms" | "--seeds"
            | "--first-seed" | "--p-attack" => skip = true,
            "--no-log" | "--print-config" => {}
            _ => out.push(a.clone()),
        }
    }
    out
}

/// The `results/rl/*.csv` files a block writes by redirection.
fn redirected_csvs(block: &[String]) -> Vec<String> {
    block
        .iter()
        .flat_map(|line| {
            let words: Vec<&str> = line.split_whitespace().collect();
            words
                .windows(2)
                .filter(|w| {
                    w[0] == ">" && w[1].starts_with("results/rl/") && w[1].ends_with(".csv")
                })
                .map(|w| w[1].to_string())
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The set of values of the `algorithm` column of a CSV.
fn algorithms_of(path: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let column = header
        .iter()
        .position(|h| *h == "algorithm")
        .unwrap_or_else(|| panic!("{}: no algorithm column", path.display()));
    lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').nth(column).unwrap_or("").to_string())
        .collect()
}

/// The `algorithm` that `rfx rl train ARGS --print-config` resolves, run from the
/// repository's root as the docs' commands are.
fn resolved_algorithm(root: &Path, args: &[String]) -> Result<String, String> {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rfx"))
        .current_dir(root)
        .args(["rl", "train"])
        .args(args)
        .arg("--print-config")
        .output()
        .map_err(|e| e.to_string())?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(String::from_utf8_lossy(&out.stderr).to_string());
    }
    stdout
        .lines()
        .find_map(|l| l.strip_prefix("algorithm = "))
        .map(|v| v.trim().trim_matches('"').to_string())
        .ok_or_else(|| format!("no algorithm in the printed settings:\n{stdout}"))
}

#[test]
fn every_documented_rl_command_trains_what_its_csv_records() {
    let root = root();
    let mut failures = Vec::new();
    let (mut trains, mut compares) = (0, 0);
    for page in all_pages(&root) {
        let text = std::fs::read_to_string(&page).unwrap();
        let name = page
            .strip_prefix(&root)
            .unwrap_or(&page)
            .display()
            .to_string();
        let blocks = match sh_blocks(&text) {
            Ok(blocks) => blocks,
            Err(e) => {
                failures.push(format!("{name}: {e}"));
                continue;
            }
        };
        for block in blocks {
            let csvs = redirected_csvs(&block);
            for line in &block {
                if let Some(args) = rl_args(line, "train") {
                    trains += 1;
                    let algorithm = match resolved_algorithm(&root, &settings_only(&args)) {
                        Ok(a) => a,
                        Err(e) => {
                            failures.push(format!("{name}: `{line}`: {e}"));
                            continue;
                        }
                    };
                    for csv in &csvs {
                        let found = algorithms_of(&root.join(csv));
                        if found != BTreeSet::from([algorithm.clone()]) {
                            failures.push(format!(
                                "{name}: `{line}` trains {algorithm}, {csv} records {found:?}"
                            ));
                        }
                    }
                }
                if let Some(args) = rl_args(line, "compare") {
                    compares += 1;
                    let named: BTreeSet<String> = flag(&args, "--algorithms")
                        .unwrap_or("ppo,a-ppo,dqn,ddqn")
                        .split(',')
                        .map(str::to_string)
                        .collect();
                    // The settings must resolve too (compare sets the algorithm per run).
                    if let Err(e) = resolved_algorithm(&root, &settings_only(&args)) {
                        failures.push(format!("{name}: `{line}`: {e}"));
                    }
                    let Some(csv) = flag(&args, "--out").filter(|o| o.starts_with("results/"))
                    else {
                        continue;
                    };
                    let found = algorithms_of(&root.join(csv));
                    if found.is_empty() || !found.is_subset(&named) {
                        failures.push(format!(
                            "{name}: `{line}` trains {named:?}, {csv} records {found:?}"
                        ));
                    }
                }
            }
        }
    }
    assert!(
        trains > 0 && compares > 0,
        "found {trains} train and {compares} compare commands: the pages moved?"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
