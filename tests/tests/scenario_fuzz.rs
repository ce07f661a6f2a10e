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
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &dsmpc::RunSettings::default())));
            prop_assert!(run.is_ok(), "a run panicked on:\n{text}");
        }
    }
}

/// A team drawn from two same-named fleets: per agent its model and
/// whether its formation function is the other fleet's (one in four), per obstacle the fleets whose barrier
/// encodes it, and the fleets whose barrier between agents avoidance is
/// given (0: no avoidance, 1: a's, 2: b's, 3: both).
#[derive(Clone, Debug)]
struct Team {
    agents: Vec<(bool, bool)>,
    obstacles: Vec<(bool, bool)>,
    avoidance: u8,
}

fn team() -> impl Strategy<Value = Team> {
    let pair = (any::<bool>(), any::<bool>());
    let agent = (any::<bool>(), (0..4u8).prop_map(|k| k > 0));
    (
        proptest::collection::vec(agent, 1..5),
        proptest::collection::vec(pair, 0..3),
        0..4u8,
    )
        .prop_map(|(agents, obstacles, avoidance)| Team {
            agents,
            obstacles,
            avoidance,
        })
}

fn builder(t: &Team) -> dsmpc::ProblemBuilder {
    use dsmpc_tests::fleets::{agent_a, agent_b, fleet_a, fleet_b};
    let mut b = dsmpc_tests::fleets::team();
    (b.agents, b.edges, b.obstacles) = (Vec::new(), Vec::new(), Vec::new());
    for (k, &(in_a, own_lyapunov)) in t.agents.iter().enumerate() {
        let (name, y) = (format!("agent{k}"), 2.0 - 0.8 * k as f64);
        let agent = match (in_a, own_lyapunov) {
            (true, true) => agent_a(&name, y),
            (true, false) => agent_a(&name, y).lyapunov(&fleet_b::formation::Lyapunov, &[]),
            (false, false) => agent_b(&name, y).lyapunov(&fleet_a::formation::Lyapunov, &[]),
            (false, true) => agent_b(&name, y),
        };
        let (leader, offset) = if in_a {
            ("La", vec![0.0; 2])
        } else {
            ("Lb", vec![0.0; 4])
        };
        b = b.agent(agent).edge(leader, &name, &offset);
    }
    for (k, &(a, other)) in t.obstacles.iter().enumerate() {
        let rock = [("cx", 0.0), ("cy", 3.0 * k as f64 - 3.0), ("r", 0.3)];
        let name = format!("rock{k}");
        b = match (a, other) {
            (true, false) => b.obstacle(&name, &fleet_a::rock::Barrier, &rock),
            (false, false) => b.obstacle(&name, &fleet_b::rock::Barrier, &rock),
            _ => b
                .obstacle(&name, &fleet_a::rock::Barrier, &rock)
                .obstacle(&name, &fleet_b::rock::Barrier, &rock),
        };
    }
    let (a, other): (&'static dyn dsmpc::SafetyBarrier, &'static dyn dsmpc::SafetyBarrier) =
        (&fleet_a::apart::Barrier, &fleet_b::apart::Barrier);
    match t.avoidance {
        1 => b = b.avoidance(0.3, 0.4, &[a]),
        2 => b = b.avoidance(0.3, 0.4, &[other]),
        3 => b = b.avoidance(0.3, 0.4, &[a, other]),
        _ => {}
    }
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 100, ..ProptestConfig::default() })]
    /// Teams of same-named declarations, mixed every way: the builder
    /// accepts or rejects with a message, never panics, and what it
    /// accepts runs without a panic. A scenario file that names the shared
    /// name is an error naming both declarations.
    #[test]
    fn same_named_declarations_never_panic(t in team()) {
        let built = std::panic::catch_unwind(|| builder(&t).build());
        prop_assert!(built.is_ok(), "build panicked on {t:?}");
        match built.unwrap() {
            Err(e) => prop_assert!(!e.to_string().is_empty()),
            Ok(problem) => {
                let problem = problem.with_steps(2);
                let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &dsmpc::RunSettings::default())
                }));
                prop_assert!(run.is_ok(), "a run panicked on {t:?}");
            }
        }
        let catalog = dsmpc::Catalog::built_in()
            .with_model(&dsmpc_tests::fleets::fleet_a::vehicle::Model)
            .with_model(&dsmpc_tests::fleets::fleet_b::vehicle::Model);
        let text = BASES[0].replace("model = \"paper_vehicle\"", "model = \"vehicle\"");
        let e = dsmpc::parse_scenario(&text, "fleets.toml", &catalog).err().expect("an ambiguous name");
        prop_assert!(e.message.contains("fleet_a::vehicle") && e.message.contains("fleet_b::vehicle"), "{e}");
    }
}
