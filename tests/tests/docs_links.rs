//! Every relative link and anchor in README.md and docs/ resolves, and so
//! does every `docs/….md#anchor` that a source file cites: a file that
//! exists inside the repository and, for an anchor, a heading or an
//! explicit `<a id="…">` of that file. External links (a scheme such as
//! `https:`) are not fetched.

use std::collections::BTreeSet;
use std::fs;
use std::path::{Component, Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// README.md and every Markdown file under docs/.
fn book(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![root.join("README.md")];
    walk(&root.join("docs"), &mut |p| {
        if p.extension().is_some_and(|e| e == "md") {
            files.push(p.to_path_buf());
        }
    });
    files
}

fn walk(dir: &Path, visit: &mut dyn FnMut(&Path)) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    let mut paths: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
    paths.sort();
    for path in paths {
        let name = path.file_name().unwrap().to_string_lossy();
        if path.is_dir() {
            if !matches!(name.as_ref(), "target" | "node_modules" | ".git") {
                walk(&path, visit);
            }
        } else {
            visit(&path);
        }
    }
}

/// The lines of `text` outside fenced code blocks, with inline code spans
/// blanked, each with its number.
fn prose(text: &str) -> Vec<(usize, String)> {
    let mut fence: Option<&str> = None;
    let mut lines = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        let marker = ["```", "~~~"].into_iter().find(|m| trimmed.starts_with(m));
        match (fence, marker) {
            (None, Some(m)) => fence = Some(m),
            (Some(f), Some(m)) if f == m => fence = None,
            (None, None) => lines.push((i + 1, blank_code_spans(line))),
            _ => {}
        }
    }
    lines
}

fn blank_code_spans(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
            out.push(' ');
        } else {
            out.push(if in_code { ' ' } else { c });
        }
    }
    out
}

/// The targets of the inline links and images of a line, and of its HTML
/// `href="…"` and `src="…"` attributes.
fn targets(line: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let end = after.find(')').unwrap_or(after.len());
        let target = after[..end].split_whitespace().next().unwrap_or("");
        found.push(target.trim_matches(|c| c == '<' || c == '>').to_string());
        rest = &after[end..];
    }
    for attr in ["href=\"", "src=\""] {
        let mut rest = line;
        while let Some(at) = rest.find(attr) {
            let after = &rest[at + attr.len()..];
            let end = after.find('"').unwrap_or(after.len());
            found.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    found
}

/// GitHub's anchor of a heading: lower case, punctuation dropped (but `-`
/// and `_`), spaces as hyphens.
fn slug(heading: &str) -> String {
    let mut text = String::new();
    let mut rest = heading;
    // A link in a heading contributes its text.
    while let Some(open) = rest.find('[') {
        text.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        match after.find("](") {
            Some(close) => {
                text.push_str(&after[..close]);
                let tail = &after[close + 2..];
                rest = &tail[tail.find(')').map_or(tail.len(), |e| e + 1)..];
            }
            None => {
                text.push('[');
                rest = after;
            }
        }
    }
    text.push_str(rest);
    text.to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, ' ' | '-' | '_'))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors a Markdown file defines: its headings' slugs (with GitHub's
/// `-1`, `-2` for repeated ones) and every explicit `id="…"` or `name="…"`.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut set = BTreeSet::new();
    for (_, line) in prose(text) {
        for attr in ["id=\"", "name=\""] {
            let mut rest = line.as_str();
            while let Some(at) = rest.find(attr) {
                let after = &rest[at + attr.len()..];
                let end = after.find('"').unwrap_or(after.len());
                set.insert(after[..end].to_string());
                rest = &after[end..];
            }
        }
    }
    // Headings keep their code spans' text, so read them from the raw lines.
    let raw: Vec<&str> = text.lines().collect();
    for (number, _) in prose(text) {
        let line = raw[number - 1];
        let hashes = line.chars().take_while(|c| *c == '#').count();
        if (1..=6).contains(&hashes) && line[hashes..].starts_with(' ') {
            let base = slug(line[hashes..].trim());
            let mut candidate = base.clone();
            let mut n = 0;
            while set.contains(&candidate) {
                n += 1;
                candidate = format!("{base}-{n}");
            }
            set.insert(candidate);
        }
    }
    set
}

/// `path` with `.` and `..` resolved, or `None` where it leaves `root`.
fn normalise(root: &Path, path: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for part in path.components() {
        match part {
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    out.starts_with(root).then_some(out)
}

/// Why `target`, linked from `from`, does not resolve, if it does not.
fn broken(root: &Path, from: &Path, target: &str) -> Option<String> {
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a)),
        None => (target, None),
    };
    let file = if path.is_empty() {
        from.to_path_buf()
    } else {
        match normalise(root, &from.parent().unwrap().join(path)) {
            Some(file) => file,
            None => return Some("leaves the repository".into()),
        }
    };
    if !file.exists() {
        return Some(format!("{} does not exist", file.strip_prefix(root).unwrap().display()));
    }
    let anchor = anchor?;
    if file.extension().is_none_or(|e| e != "md") {
        return Some("an anchor into a file that is not Markdown".into());
    }
    let defined = anchors(&fs::read_to_string(&file).unwrap());
    (!defined.contains(anchor))
        .then(|| format!("no anchor `{anchor}` in {}", file.strip_prefix(root).unwrap().display()))
}

fn is_external(target: &str) -> bool {
    let scheme = target.split(':').next().unwrap_or("");
    target.contains(':') && !scheme.is_empty() && scheme.chars().all(|c| c.is_ascii_alphanumeric() || c == '+')
}

#[test]
fn every_link_and_anchor_of_the_book_resolves() {
    let root = root();
    let mut problems = Vec::new();
    let mut checked = 0;
    for file in book(&root) {
        let text = fs::read_to_string(&file).unwrap();
        for (number, line) in prose(&text) {
            for target in targets(&line) {
                if target.is_empty() || is_external(&target) {
                    continue;
                }
                checked += 1;
                if let Some(why) = broken(&root, &file, &target) {
                    let name = file.strip_prefix(&root).unwrap().display();
                    problems.push(format!("{name}:{number}: `{target}`: {why}"));
                }
            }
        }
    }
    assert!(checked > 50, "only {checked} links found: is the parser broken?");
    assert!(problems.is_empty(), "broken links:\n{}", problems.join("\n"));
}

/// The `docs/….md` citations of a source text, e.g. `docs/method.md#psi-chain`.
fn citations(text: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("docs/") {
            let after = &rest[at..];
            let end = after
                .find(|c: char| !(c.is_ascii_alphanumeric() || "/._-#".contains(c)))
                .unwrap_or(after.len());
            let cited = after[..end].trim_end_matches('.');
            if cited.contains(".md") {
                found.push((i + 1, cited.to_string()));
            }
            rest = &after[end.max(1)..];
        }
    }
    found
}

#[test]
fn every_page_and_anchor_the_code_cites_exists() {
    let root = root();
    let mut problems = Vec::new();
    walk(&root, &mut |path| {
        let source = ["rs", "toml", "py", "mjs", "sh"];
        if !path.extension().is_some_and(|e| source.iter().any(|s| e == *s)) && !path.ends_with(".ci/run") {
            return;
        }
        let Ok(text) = fs::read_to_string(path) else { return };
        for (number, cited) in citations(&text) {
            if let Some(why) = broken(&root, &root.join("README.md"), &cited) {
                let name = path.strip_prefix(&root).unwrap().display();
                problems.push(format!("{name}:{number}: `{cited}`: {why}"));
            }
        }
    });
    assert!(
        problems.is_empty(),
        "citations that do not resolve:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_link_parser_reads_what_it_should() {
    assert_eq!(slug("The per-agent subproblem"), "the-per-agent-subproblem");
    assert_eq!(
        slug("Where the paper is ambiguous, what we chose"),
        "where-the-paper-is-ambiguous-what-we-chose"
    );
    assert_eq!(slug("`dsmpc run`: one controller"), "dsmpc-run-one-controller");
    assert_eq!(slug("See [the method](method.md)"), "see-the-method");
    let line = blank_code_spans("a [link](x.md#y) and `[not](z.md)` and <a href=\"w.md\">w</a>");
    assert_eq!(targets(&line), ["x.md#y", "w.md"]);
    let text = "# Title\n\n```\n# not a heading\n```\n## Title\n<a id=\"eq-psi\"></a>\n";
    let set = anchors(text);
    assert!(set.contains("title") && set.contains("title-1") && set.contains("eq-psi"));
    assert!(!set.contains("not-a-heading"));
    assert!(is_external("https://zenoh.io") && !is_external("method.md#psi"));
    assert_eq!(
        citations("// see docs/method.md#psi-chain."),
        [(1, "docs/method.md#psi-chain".to_string())]
    );
}

/// The inline code spans of a Markdown text outside its fenced blocks, as
/// CommonMark reads them (a run of backticks up to the next run of as many,
/// across line breaks but not blank lines), each with the line it opens on
/// and the text of that line before it.
fn code_spans(text: &str) -> Vec<(usize, String, String)> {
    let raw: Vec<&str> = text.lines().collect();
    let mut paragraphs: Vec<Vec<usize>> = Vec::new();
    let mut last = None;
    for (number, _) in prose(text) {
        if raw[number - 1].trim().is_empty() {
            last = None;
            continue;
        }
        if last != Some(number - 1) {
            paragraphs.push(Vec::new());
        }
        paragraphs.last_mut().unwrap().push(number);
        last = Some(number);
    }
    let mut spans = Vec::new();
    for numbers in paragraphs {
        let mut joined = String::new();
        let mut starts = Vec::new();
        for n in numbers {
            starts.push((joined.len(), n));
            joined.push_str(raw[n - 1]);
            joined.push('\n');
        }
        let bytes = joined.as_bytes();
        let mut runs = Vec::new();
        let mut k = 0;
        while k < bytes.len() {
            let start = k;
            while k < bytes.len() && bytes[k] == b'`' {
                k += 1;
            }
            if k > start {
                runs.push((start, k));
            } else {
                k += 1;
            }
        }
        let mut i = 0;
        while i < runs.len() {
            let (open, body) = runs[i];
            match (i + 1..runs.len()).find(|&j| runs[j].1 - runs[j].0 == body - open) {
                Some(j) => {
                    let &(line_start, number) = starts.iter().rev().find(|(s, _)| *s <= open).unwrap();
                    let code = joined[body..runs[j].0].replace('\n', " ");
                    spans.push((number, code.trim().to_string(), joined[line_start..open].to_string()));
                    i = j + 1;
                }
                None => i += 1,
            }
        }
    }
    spans
}

/// The test a code span names, if it names one: `NAME` or `FILE.rs::NAME`,
/// NAME in snake case with at least three underscores, or ending in
/// `_report` (the ignored report tests), or right after the word "test".
fn cited_test(code: &str, before: &str) -> Option<String> {
    let name = code.rsplit_once(".rs::").map_or(code, |(_, name)| name);
    let snake = name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    let after_test = before.split_whitespace().last() == Some("test");
    let cited = name.matches('_').count() >= 3 || name.ends_with("_report") || after_test;
    (snake && cited).then(|| name.to_string())
}

/// The test filter of a `cargo test ... -- [flags] NAME` command on a line.
fn filters(line: &str) -> Vec<String> {
    let Some((_, command)) = line.split_once("cargo test") else {
        return Vec::new();
    };
    let command = command.split('`').next().unwrap_or("");
    let Some((_, args)) = command.split_once(" -- ") else {
        return Vec::new();
    };
    args.split_whitespace()
        .take_while(|w| !w.starts_with('#'))
        .filter(|w| !w.starts_with('-'))
        .map(str::to_string)
        .collect()
}

/// Every test that README.md and docs/ cite by name is a `fn NAME(` of
/// some `.rs` file of the repository. A test is cited by an inline code
/// span that `cited_test` accepts (snake case and at least three
/// underscores, a `_report`, or right after the word "test", bare or as
/// `FILE.rs::NAME`), and by the filter of a `cargo test ... -- NAME`
/// command, in prose or in a code block.
#[test]
fn every_test_the_docs_cite_exists() {
    let root = root();
    let mut sources = Vec::new();
    walk(&root, &mut |path| {
        if path.extension().is_some_and(|e| e == "rs") {
            sources.push(fs::read_to_string(path).unwrap_or_default());
        }
    });
    let mut cited = Vec::new();
    for file in book(&root) {
        let text = fs::read_to_string(&file).unwrap();
        let name = file.strip_prefix(&root).unwrap().display().to_string();
        for (number, code, before) in code_spans(&text) {
            if let Some(test) = cited_test(&code, &before) {
                cited.push((name.clone(), number, test));
            }
        }
        for (i, line) in text.lines().enumerate() {
            for test in filters(line) {
                cited.push((name.clone(), i + 1, test));
            }
        }
    }
    assert!(
        cited.len() >= 10,
        "only {} tests cited: is the parser broken?",
        cited.len()
    );
    let missing: Vec<String> = (cited.iter())
        .filter(|(_, _, test)| !sources.iter().any(|s| s.contains(&format!("fn {test}("))))
        .map(|(file, number, test)| format!("{file}:{number}: `{test}`"))
        .collect();
    assert!(
        missing.is_empty(),
        "tests the docs cite that no .rs file defines:\n{}",
        missing.join("\n")
    );
}

#[test]
fn the_test_citation_parser_reads_what_it_should() {
    let spans: Vec<String> = (code_spans("``a `b` c`` and `d\ne`\n\n`f").into_iter())
        .map(|(_, code, _)| code)
        .collect();
    assert_eq!(spans, ["a `b` c", "d e"]);
    assert_eq!(cited_test("tests/tests/x.rs::a_b_c_d", "").as_deref(), Some("a_b_c_d"));
    assert_eq!(cited_test("ui", "the report test ").as_deref(), Some("ui"));
    assert_eq!(cited_test("min_agent_d", "the "), None);
    assert_eq!(cited_test("dsmpc::heard_by_all_of_them", ""), None);
    assert_eq!(
        filters("    cargo test -p x --test y -- --ignored sweep_report # z"),
        ["sweep_report"]
    );
}
