//! Mutated scenario files never panic the loader, every rejection names
//! the file and a line, and a problem that loads does not panic a run: the
//! paper's scenario, and mixed teams with avoidance of every pair.

use proptest::prelude::*;

/// The files mutated: one model with edges; two and three models, with and
/// without edges between agents, avoiding each other as they meet.
const BASES: [&str; 3] = [
    include_str!("../../scenarios/paper-3v.toml"),
    include_str!("../../scenarios/crossing.toml"),
    include_str!("../../scenarios/mixed-team.toml"),
];

/// Replacement tokens for a value: odd numbers, wrong types, broken syntax.
const TOKENS: [&str; 14] = [
    "nan", "inf", "-inf", "-1.0", "0", "1e308", "-1e308", "\"x\"", "[]", "[1.0]", "{}", "true", "= =", "",
];

#[derive(Clone, Debug)]
enum Mutation {
    DeleteLine(usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
    ReplaceNumber(usize, usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (0..200usize).prop_map(Mutation::DeleteLine),
        (0..200usize).prop_map(Mutation::DuplicateLine),
        (0..200usize, 0..200usize).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        (0..400usize, 0..TOKENS.len()).prop_map(|(a, b)| Mutation::ReplaceNumber(a, b)),
        (0..3000usize).prop_map(Mutation::Truncate),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let n = lines.len();
    if n == 0 {
        return text.to_string();
    }
    match *m {
        Mutation::DeleteLine(i) => {
            lines.remove(i % n);
        }
        Mutation::DuplicateLine(i) => {
            let l = lines[i % n].clone();
            lines.insert(i % n, l);
        }
        Mutation::SwapLines(a, b) => lines.swap(a % n, b % n),
        Mutation::ReplaceNumber(k, t) => {
            // The k-th number-looking token of the file.
            let joined = lines.join("\n");
            let spans: Vec<(usize, usize)> = joined
                .char_indices()
                .filter(|(i, c)| {
                    (c.is_ascii_digit() || *c == '-') && (*i == 0 || !joined.as_bytes()[i - 1].is_ascii_alphanumeric())
                })
                .map(|(i, _)| {
                    let end = joined[i..]
                        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
                        .map_or(joined.len(), |e| i + e);
                    (i, end)
                })
                .collect();
            if spans.is_empty() {
                return joined;
            }
            let (a, b) = spans[k % spans.len()];
            return format!("{}{}{}", &joined[..a], TOKENS[t], &joined[b..]);
        }
        Mutation::Truncate(len) => {
            let joined = lines.join("\n");
            let cut = (0..=len.min(joined.len()))
                .rev()
                .find(|&c| joined.is_char_boundary(c))
                .unwrap_or(0);
            return joined[..cut].to_string();
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]
    #[test]
    fn mutated_scenarios_never_panic(base in 0..BASES.len(), mutations in proptest::collection::vec(mutation(), 1..4)) {
        let text = mutations.iter().fold(BASES[base].to_string(), |t, m| apply(&t, m));
        let result = std::panic::catch_unwind(|| dsmpc::parse_scenario(&text, "fuzz.toml", &dsmpc::Catalog::built_in()));
        prop_assert!(result.is_ok(), "the loader panicked on:\n{text}");
        if let Ok(Err(e)) = &result {
            let message = e.to_string();
            prop_assert!(message.starts_with("fuzz.toml:"), "{message}");
            prop_assert!(e.line > 0 || e.field == "format", "no line: {message}");
            prop_assert!(!e.message.is_empty());
        }
        if let Ok(Ok(problem)) = result {
            let problem = problem.with_steps(2);
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| dsmpc::run_controller(&problem, dsmpc::Controller::Dsmpc, &dsmpc::RunSettings::default())));
            prop_assert!(run.is_ok(), "a run panicked on:\n{text}");
        }
    }
}
