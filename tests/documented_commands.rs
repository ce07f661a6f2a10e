//! Every `dsmpc ...` command line that README.md and docs/ show (in a code
//! block or span, or as `cargo run --release -- ...`) parses with the
//! command line's own argument definitions: no option renamed or gone
//! stays in the docs. Placeholders in capitals (`SCENARIO`, `DIR`, `N`)
//! stand for values.
#![allow(dead_code)]

use clap::{Parser, Subcommand, ValueEnum};
use dsmpc::cli::{controller, InfeasiblePolicy, RunOptions, SolverArgs};
use std::path::{Path, PathBuf};

include!("../src/args.rs");

fn markdown_files(dir: &Path, files: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            markdown_files(&path, files);
        } else if path.extension().is_some_and(|e| e == "md") {
            files.push(path);
        }
    }
}

/// The `dsmpc` command lines `text` shows, with their line numbers: in
/// fenced and indented code blocks (continuation lines joined: a trailing
/// `\\`, or a synopsis line that goes on with `[` or `--`; comments,
/// prompts and a synopsis's description after two spaces dropped) and in
/// code spans (marked).
fn command_lines(text: &str) -> Vec<(usize, String, bool)> {
    let mut found: Vec<(usize, String, bool)> = Vec::new();
    let mut fenced = false;
    let mut open = false;
    for (i, raw) in text.lines().enumerate() {
        if raw.trim_start().starts_with("```") {
            (fenced, open) = (!fenced, false);
            continue;
        }
        let block = fenced || raw.starts_with("    ");
        if !block {
            open = false;
            for span in raw.split('`').skip(1).step_by(2) {
                if span.starts_with("dsmpc ") {
                    found.push((i + 1, span.to_string(), true));
                }
            }
            continue;
        }
        let line = raw.trim().trim_start_matches("$ ");
        let line = line.split(" #").next().unwrap_or("").split("  ").next().unwrap_or("");
        let line = line.replace("cargo run --release --", "dsmpc");
        let goes_on = line.starts_with('[') || line.starts_with("--");
        match found.last_mut() {
            Some((_, before, false)) if open && goes_on => {
                *before = format!("{} {line}", before.trim_end_matches('\\'))
            }
            _ if line.starts_with("dsmpc ") => found.push((i + 1, line.to_string(), false)),
            _ => {
                open = false;
                continue;
            }
        }
        open = true;
    }
    found
}

/// A command line as its words: cut at a pipe, `&&`, `;` or a redirection;
/// an optional part `[...]` taken with its first alternative (`[solver
/// options]` and `...` dropped); a placeholder in capitals (`SCENARIO`,
/// `N`) given a value.
fn words(command: &str) -> Vec<String> {
    let mut depth = 0;
    let end = command.find(|c: char| {
        depth += (c == '[') as i32 - (c == ']') as i32;
        depth == 0 && matches!(c, '|' | ';' | '>' | '&')
    });
    let command = &command[..end.unwrap_or(command.len())];
    let mut words = Vec::new();
    let (mut optional, mut other_alternative) = (false, false);
    for word in command.split_whitespace() {
        let (starts, ends) = (word.starts_with('['), word.ends_with(']'));
        let word = word.trim_matches(['[', ']', '"', '\'', '\\']).trim_end_matches("...");
        if starts {
            optional = true;
        }
        other_alternative |= optional && word == "|";
        let skip = word.is_empty() || other_alternative || (optional && (word == "solver" || word == "options"));
        if !skip {
            let first = word.split('|').next().unwrap_or(word);
            let placeholder = first
                .chars()
                .all(|c| c.is_ascii_uppercase() || c == '_' || c == ',' || c == '.');
            // A placeholder's value: a number, which every option taking
            // a value accepts but the controller's name.
            let value = match words.last().is_some_and(|w: &String| w == "--controller") {
                true => "dsmpc",
                false => "1",
            };
            words.push(if placeholder {
                value.to_string()
            } else {
                first.to_string()
            });
        }
        if ends {
            (optional, other_alternative) = (false, false);
        }
    }
    words
}

#[test]
fn every_command_line_the_docs_show_parses() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![root.join("README.md")];
    markdown_files(&root.join("docs"), &mut files);
    let (mut checked, mut wrong) = (0, Vec::new());
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        for (line, command, span) in command_lines(&text) {
            let words = words(&command);
            // `dsmpc = { ... }` (a dependency) and `dsmpc COMMAND` name no command.
            if words.get(1).is_none_or(|w| w == "=" || w == "1") {
                continue;
            }
            checked += 1;
            let Err(e) = Cli::try_parse_from(&words) else { continue };
            // A span in prose may name a command or an option without all
            // its arguments (`dsmpc run`, `dsmpc gen task --seed`).
            use clap::error::ErrorKind::*;
            let fragment = matches!(
                e.kind(),
                MissingRequiredArgument | DisplayHelpOnMissingArgumentOrSubcommand
            ) || (e.kind() == InvalidValue && words.last().is_some_and(|w| w.starts_with("--")));
            if !(span && fragment) {
                let first = e.to_string().lines().next().unwrap_or_default().to_string();
                wrong.push(format!(
                    "{}:{line}: `{command}`: {first}",
                    file.strip_prefix(root).unwrap().display()
                ));
            }
        }
    }
    assert!(
        checked >= 20,
        "only {checked} command lines found: the reader is broken"
    );
    assert!(
        wrong.is_empty(),
        "{} of {checked} command lines do not parse:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}
