//! Every shell command of README.md and docs/*.md still runs: each line of a ```sh block is
//! checked against what it needs. `cargo run --release -- ARGS` must parse with the CLI's
//! parser and name existing input files; `--example NAME`, `cargo test [-p PACKAGE] --test NAME [MODULE::]`,
//! `python -m MODULE`, `python SCRIPT.py`, `bash SCRIPT.sh` and the Python set-up commands
//! must name files of this repository. Any other command fails the test, so a new kind of
//! command cannot slip into the docs unchecked.

use std::path::{Path, PathBuf};

use crate::common::root;

/// README.md and every `docs/*.md`, in a fixed order: the manuals, whose commands are one
/// per line. The results pages (RESULTS.md, `docs/results/`) also hold shell loops and
/// pipelines that regenerate their tables; `documented_rl` reads those pages' `rfx rl`
/// commands ([`all_pages`]).
fn doc_pages(root: &Path) -> Vec<PathBuf> {
    let mut pages = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .map(|dir| {
            dir.filter_map(|entry| entry.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "md"))
                .collect()
        })
        .unwrap_or_default();
    docs.sort();
    pages.extend(docs);
    pages
}

/// README.md, RESULTS.md and every Markdown page under `docs/`, in a fixed order.
pub(crate) fn all_pages(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for path in entries.filter_map(|e| e.ok().map(|e| e.path())) {
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    let mut docs = Vec::new();
    walk(&root.join("docs"), &mut docs);
    docs.sort();
    let mut pages = vec![root.join("README.md"), root.join("RESULTS.md")];
    pages.extend(docs);
    pages
}

/// A shell command of a doc page: the line it starts on, the index of its ```sh block on
/// the page, and its text, with continuation lines joined and comments removed.
#[derive(Debug, PartialEq)]
pub(crate) struct Command {
    pub(crate) line: usize,
    pub(crate) block: usize,
    pub(crate) text: String,
}

/// Fences whose commands this test would not see: the docs write shell commands in ```sh.
const OTHER_SHELLS: [&str; 5] = ["bash", "shell", "console", "zsh", "shell-session"];

/// The commands of the ```sh blocks of `markdown`; an error for a shell block under another
/// name or an unclosed block.
pub(crate) fn sh_commands(markdown: &str) -> Result<Vec<Command>, String> {
    let mut commands = Vec::new();
    // The fence we are in (its info string's first word), if any.
    let mut fence: Option<String> = None;
    // A command whose line ended with a backslash: its first line and text so far.
    let mut pending: Option<(usize, String)> = None;
    // The ```sh blocks opened so far.
    let mut blocks = 0;
    for (index, raw) in markdown.lines().enumerate() {
        let number = index + 1;
        let trimmed = raw.trim();
        if let Some(info) = trimmed.strip_prefix("```") {
            match &fence {
                None => {
                    let kind = info.split_whitespace().next().unwrap_or("").to_string();
                    if OTHER_SHELLS.contains(&kind.as_str()) {
                        return Err(format!(
                            "line {number}: a ```{kind} block; write shell commands in ```sh \
                             so that this test checks them"
                        ));
                    }
                    if kind == "sh" {
                        blocks += 1;
                    }
                    fence = Some(kind);
                }
                Some(_) if info.trim().is_empty() => {
                    if let Some((line, _)) = pending.take() {
                        return Err(format!("line {line}: the command's last line ends in \\"));
                    }
                    fence = None;
                }
                Some(_) => {}
            }
            continue;
        }
        if fence.as_deref() != Some("sh") {
            continue;
        }
        let code = strip_comment(raw).trim_end();
        let (continued, code) = match code.strip_suffix('\\') {
            Some(head) => (true, head),
            None => (false, code),
        };
        let (line, mut text) = pending.take().unwrap_or((number, String::new()));
        if !text.is_empty() {
            text.push(' ');
        }
        text.push_str(code.trim());
        if continued {
            pending = Some((line, text));
        } else if !text.trim().is_empty() {
            commands.push(Command {
                line,
                block: blocks - 1,
                text: text.trim().to_string(),
            });
        }
    }
    if fence.is_some() {
        return Err("a code block is never closed".to_string());
    }
    Ok(commands)
}

/// `line` up to a comment: a `#` at the start or after whitespace, outside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    let mut previous = ' ';
    for (i, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '\'' || c == '"' => quote = Some(c),
            None if c == '#' && previous.is_whitespace() => return &line[..i],
            None => {}
        }
        previous = c;
    }
    line
}

/// A command's words, as a shell splits them (single and double quotes, no expansion).
fn words(text: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut word: Option<String> = None;
    let mut quote = None;
    for c in text.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => word.get_or_insert_with(String::new).push(c),
            None if c == '\'' || c == '"' => {
                quote = Some(c);
                word.get_or_insert_with(String::new);
            }
            None if c.is_whitespace() => out.extend(word.take()),
            None => word.get_or_insert_with(String::new).push(c),
        }
    }
    if quote.is_some() {
        return Err("an unclosed quote".to_string());
    }
    out.extend(word.take());
    Ok(out)
}

/// Shell syntax this test does not follow: a command using it is not covered.
const OPERATORS: [&str; 9] = ["|", "||", "&&", ";", "&", ">", ">>", "<", "2>"];

/// Python interpreters the docs may name.
const PYTHONS: [&str; 3] = [".venv/bin/python", "python", "python3"];

/// Checks one command's words (environment assignments such as `RAYON_NUM_THREADS=1` in
/// front are allowed); the error says what is wrong.
fn check(root: &Path, words: &[String]) -> Result<(), String> {
    if let Some(op) = words.iter().find(|w| OPERATORS.contains(&w.as_str())) {
        return Err(format!(
            "`{op}`: pipelines, lists and redirections are not covered by this test; write \
             one command per line"
        ));
    }
    let start = words
        .iter()
        .position(|w| !is_assignment(w))
        .unwrap_or(words.len());
    let words: Vec<&str> = words[start..].iter().map(String::as_str).collect();
    match words.as_slice() {
        ["cargo", "run", rest @ ..] => check_cargo_run(root, rest),
        ["cargo", "test", rest @ ..] => check_cargo_test(root, rest),
        [python, "-m", module, rest @ ..] if PYTHONS.contains(python) => {
            let file = module_file(root, module)
                .ok_or_else(|| format!("no module {module} under crates/py/python/"))?;
            check_inputs(root, rest).map_err(|e| format!("{}: {e}", file.display()))
        }
        [python, script, rest @ ..] if PYTHONS.contains(python) && script.ends_with(".py") => {
            exists(root, script)?;
            check_inputs(root, rest)
        }
        ["bash", script, rest @ ..] if script.ends_with(".sh") => {
            exists(root, script)?;
            check_inputs(root, rest)
        }
        [pip, "install", rest @ ..] if pip.ends_with("pip") => check_path_arguments(root, rest),
        [maturin, "develop", rest @ ..] if maturin.ends_with("maturin") => {
            check_path_arguments(root, rest)
        }
        [] => Err("no command after the environment assignments".to_string()),
        _ => Err(
            "not covered by tests/docs_commands.rs: teach it this kind of command, or write \
             the command differently"
                .to_string(),
        ),
    }
}

/// `NAME=value`, an environment assignment in front of a command.
fn is_assignment(word: &str) -> bool {
    match word.split_once('=') {
        Some((name, _)) => {
            !name.is_empty()
                && !name.starts_with(|c: char| c.is_ascii_digit())
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        }
        None => false,
    }
}

/// `cargo run` with `--release` and either `--example NAME [-- ARGS]` or `-- ARGS` for the
/// `rfx` CLI.
fn check_cargo_run(root: &Path, rest: &[&str]) -> Result<(), String> {
    let (cargo, args) = match rest.iter().position(|w| *w == "--") {
        Some(i) => (&rest[..i], &rest[i + 1..]),
        None => (rest, &[][..]),
    };
    let mut example = None;
    let mut release = false;
    let mut flags = cargo.iter();
    while let Some(flag) = flags.next() {
        match *flag {
            "--release" => release = true,
            "--locked" | "--quiet" | "-q" => {}
            "--example" => {
                example = Some(*flags.next().ok_or("--example without a name")?);
            }
            "--bin" => match flags.next() {
                Some(&"rfx") => {}
                other => return Err(format!("--bin {other:?}: the only binary is rfx")),
            },
            other => {
                return Err(format!("cargo run {other}: not covered by this test"));
            }
        }
    }
    if !release {
        return Err("cargo run without --release: the docs run optimised builds".to_string());
    }
    match example {
        Some(name) => {
            // The timing tools are examples too, kept with the other benchmarks.
            let bench = format!("bench/rust/{name}.rs");
            if !root.join(&bench).exists() {
                exists(root, &format!("examples/{name}.rs"))?;
            }
            check_inputs(root, args)
        }
        None => {
            parse_cli(args)?;
            check_inputs(root, args)
        }
    }
}

/// `cargo test [-p PACKAGE] --test NAME [MODULE::] [-- ARGS]`: the package is the root or a
/// crate of `crates/`, the test target exists in it (`tests/NAME.rs` or `tests/NAME/main.rs`)
/// and a module filter names a module file of that target.
fn check_cargo_test(root: &Path, rest: &[&str]) -> Result<(), String> {
    let (package, rest) = match rest {
        ["-p", package, rest @ ..] => (Some(*package), rest),
        rest => (None, rest),
    };
    let (name, filter) = match rest {
        ["--test", name, tail @ ..] if tail.first().is_none_or(|w| *w == "--") => (*name, None),
        ["--test", name, filter, tail @ ..] if tail.first().is_none_or(|w| *w == "--") => {
            (*name, Some(*filter))
        }
        _ => {
            return Err(
                "only `cargo test [-p PACKAGE] --test NAME [MODULE::] [-- ARGS]` is covered"
                    .to_string(),
            );
        }
    };
    let dir = match package {
        None | Some("rfx") => root.to_path_buf(),
        Some(package) => {
            package_dir(root, package).ok_or_else(|| format!("no package {package} in crates/"))?
        }
    };
    let tests = dir.join("tests");
    if tests.join(format!("{name}.rs")).is_file() {
        return match filter {
            None => Ok(()),
            Some(f) => Err(format!(
                "{name}.rs is one module; the filter {f} is not checked"
            )),
        };
    }
    let target = tests.join(name);
    if !target.join("main.rs").is_file() {
        return Err(format!("no test target {name} in {}", tests.display()));
    }
    match filter.map(|f| f.trim_end_matches("::")) {
        Some(module) if !target.join(format!("{module}.rs")).is_file() => Err(format!(
            "the test target {name} has no module {module} ({})",
            target.display()
        )),
        _ => Ok(()),
    }
}

/// The folder of the workspace crate whose manifest names `package`.
fn package_dir(root: &Path, package: &str) -> Option<PathBuf> {
    let crates = std::fs::read_dir(root.join("crates")).ok()?;
    crates.flatten().map(|e| e.path()).find(|dir| {
        std::fs::read_to_string(dir.join("Cargo.toml")).is_ok_and(|m| {
            m.lines()
                .any(|l| l.trim() == format!("name = \"{package}\""))
        })
    })
}

/// Parses `args` with the `rfx` CLI's own parser; asking for help or the version is fine.
fn parse_cli(args: &[&str]) -> Result<(), String> {
    let argv = std::iter::once("rfx").chain(args.iter().copied());
    match <rfx::cli::Cli as clap::Parser>::try_parse_from(argv) {
        Ok(_) => Ok(()),
        Err(e)
            if matches!(
                e.kind(),
                clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion
            ) =>
        {
            Ok(())
        }
        Err(e) => Err(format!("the rfx CLI refuses these arguments:\n{e}")),
    }
}

/// The file of Python module `module` (dotted) under crates/py/python/.
fn module_file(root: &Path, module: &str) -> Option<PathBuf> {
    let base = root.join("crates/py/python").join(module.replace('.', "/"));
    [base.with_extension("py"), base.join("__main__.py")]
        .into_iter()
        .find(|p| p.is_file())
}

/// Arguments that name input files: the value of `--config`, and paths into `examples/` or
/// `scripts/` (globs are left alone: they name a run's outputs).
fn input_paths<'a>(args: &[&'a str]) -> Vec<&'a str> {
    let mut out = Vec::new();
    let mut previous = "";
    for arg in args {
        let (flag, value) = match arg.split_once('=') {
            Some((flag, value)) if flag.starts_with("--") => (flag, value),
            _ => (previous, *arg),
        };
        let glob = value.contains(['*', '?', '[']);
        if !glob
            && (flag == "--config"
                || value.starts_with("examples/")
                || value.starts_with("scripts/"))
        {
            out.push(value);
        }
        previous = arg;
    }
    out
}

fn check_inputs(root: &Path, args: &[&str]) -> Result<(), String> {
    input_paths(args)
        .into_iter()
        .try_for_each(|path| exists(root, path))
}

/// Every argument naming a path (it holds a `/`) exists: set-up commands such as
/// `pip install -r crates/py/requirements-test.txt`.
fn check_path_arguments(root: &Path, args: &[&str]) -> Result<(), String> {
    args.iter()
        .filter(|a| !a.starts_with('-') && a.contains('/'))
        .try_for_each(|path| exists(root, path))
}

fn exists(root: &Path, path: &str) -> Result<(), String> {
    if root.join(path).exists() {
        Ok(())
    } else {
        Err(format!("{path} does not exist"))
    }
}

#[test]
fn every_documented_command_is_covered_and_valid() {
    let root = root();
    let mut count = 0;
    let mut failures = Vec::new();
    for page in doc_pages(&root) {
        let name = page
            .strip_prefix(&root)
            .unwrap_or(&page)
            .display()
            .to_string();
        let text = match std::fs::read_to_string(&page) {
            Ok(text) => text,
            Err(e) => {
                failures.push(format!("{name}: cannot read it: {e}"));
                continue;
            }
        };
        let commands = match sh_commands(&text) {
            Ok(commands) => commands,
            Err(e) => {
                failures.push(format!("{name}: {e}"));
                continue;
            }
        };
        for command in commands {
            count += 1;
            if let Err(e) = words(&command.text).and_then(|w| check(&root, &w)) {
                failures.push(format!(
                    "{name}:{}: `{}`\n  {e}",
                    command.line, command.text
                ));
            }
        }
    }
    assert!(
        count > 0,
        "no ```sh commands found in README.md or docs/*.md: the extractor or the docs broke"
    );
    assert!(
        failures.is_empty(),
        "{} of {count} documented commands fail:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn the_extractor_reads_sh_blocks_only() {
    let markdown = r#"
Text with `cargo run --release -- inline` that is not a block.

```sh
# a comment line
cargo run --release -- simulate --steps 10   # a comment
cargo run --release -- compare \
    --strategies opax,random \
    --seeds 2
RAYON_NUM_THREADS=1 .venv/bin/python -c "print('#not a comment')"
.venv/bin/python -m rfx.plot runs/*.mcap --out figures#1

```

```text
error: not a command
```

```python
print("not a shell command")
```

```sh
bash scripts/test.sh
```
"#;
    let commands = sh_commands(markdown).expect("a valid page");
    let texts: Vec<&str> = commands.iter().map(|c| c.text.as_str()).collect();
    assert_eq!(
        texts,
        [
            "cargo run --release -- simulate --steps 10",
            "cargo run --release -- compare --strategies opax,random --seeds 2",
            "RAYON_NUM_THREADS=1 .venv/bin/python -c \"print('#not a comment')\"",
            ".venv/bin/python -m rfx.plot runs/*.mcap --out figures#1",
            "bash scripts/test.sh",
        ]
    );
    let lines: Vec<usize> = commands.iter().map(|c| c.line).collect();
    assert_eq!(lines, [6, 7, 10, 11, 24]);
    assert_eq!(
        words(&commands[2].text).expect("balanced quotes"),
        [
            "RAYON_NUM_THREADS=1",
            ".venv/bin/python",
            "-c",
            "print('#not a comment')"
        ]
    );
    assert!(sh_commands("```bash\nls\n```\n").is_err());
    assert!(sh_commands("```sh\ncargo run --release -- \\\n```\n").is_err());
    assert!(sh_commands("```sh\nls\n").is_err());
}

#[test]
fn the_checks_accept_the_known_kinds_and_refuse_the_rest() {
    let root = root();
    let check_text = |text: &str| words(text).and_then(|w| check(&root, &w));
    for ok in [
        "cargo run --release -- --help",
        "cargo run --release -- simulate --env cartpole --steps 30",
        "cargo run --release --example pendulum_opax",
        "RAYON_NUM_THREADS=1 cargo run --release -- robust noise --print-config",
        "bash scripts/test.sh",
        ".venv/bin/python -m rfx.plot runs/*.mcap --out figures",
        "cargo test -p rfx-sim --test integration sim_vs_ode:: -- --nocapture",
        "cargo test --test cli layering::",
    ] {
        assert_eq!(check_text(ok), Ok(()), "{ok}");
    }
    for (bad, why) in [
        ("make all", "not covered"),
        ("cargo run --release -- simulate --env acrobot", "acrobot"),
        (
            "cargo run --release -- explore --config examples/nope.toml",
            "nope.toml",
        ),
        ("cargo run --release --example nope", "examples/nope.rs"),
        ("cargo run -- simulate", "--release"),
        ("python -m json.tool", "no module json.tool"),
        ("cargo run --release -- simulate | head", "pipelines"),
        (
            "cargo test -p rfx-sim --test integration nope::",
            "no module nope",
        ),
        (
            "cargo test -p rfx-nope --test integration",
            "no package rfx-nope",
        ),
        ("cargo test --test sim_vs_ode", "no test target sim_vs_ode"),
    ] {
        let e = check_text(bad).expect_err(bad);
        assert!(e.contains(why), "{bad}: {e}");
    }
}
