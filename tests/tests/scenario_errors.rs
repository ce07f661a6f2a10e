//! Scenario files: the shipped ones load, and every file in
//! `tests/scenarios/bad/` is rejected with the exact message on its first line
//! (`# expect: LINE: FIELD: MESSAGE`), naming the file, line and field.

use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn shipped_scenarios_load() {
    for name in ["paper-3v.toml", "paper-3v-b.toml"] {
        let p = dsmpc::load_scenario(&root().join("../scenarios").join(name), &dsmpc::Catalog::built_in()).unwrap();
        assert_eq!(p.agents().len(), 3);
        assert_eq!(p.edges().len(), 4);
        assert_eq!(p.agents()[0].barriers[0].barrier.relative_degree(), 2);
        assert_eq!(p.agents()[0].params, vec![0.1, -3.0]);
    }
}

#[test]
fn bad_scenarios_give_their_exact_message() {
    let dir = root().join("scenarios/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert!(files.len() >= 20, "only {} bad scenarios", files.len());
    let mut wrong = Vec::new();
    for path in files {
        let text = std::fs::read_to_string(&path).unwrap();
        let expected = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: no `# expect:` line", path.display()));
        let error = dsmpc::load_scenario(&path, &dsmpc::Catalog::built_in())
            .err()
            .unwrap_or_else(|| panic!("{} was accepted", path.display()));
        let expected = format!("{}:{expected}", path.display());
        if error.to_string() != expected {
            wrong.push(format!("expected {expected}\n   found {error}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn an_obstacle_may_have_gains_of_its_own_and_q_and_r_may_be_full() {
    let text = std::fs::read_to_string(root().join("../scenarios/crossing.toml")).unwrap();
    let text = text.replacen(
        "q = [2.0, 2.0, 0.5, 0.5]",
        "q = [[2.0, 0.5, 0.0, 0.0], [0.5, 2.0, 0.0, 0.0], [0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 0.0, 0.5]]\nr = [[1.0, 0.2], [0.2, 1.0]]\nphi_of = { rock-ne = [0.2, 0.6] }",
        1,
    );
    let p = dsmpc::parse_scenario(&text, "crossing", &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"));
    let east = &p.agents()[0];
    let phi = |label: &str| east.barriers.iter().find(|b| b.label == label).unwrap().phi.clone();
    assert_eq!((phi("rock-ne"), phi("rock-sw")), (vec![0.2, 0.6], vec![0.4, 0.4]));
    assert_eq!(east.q[(0, 1)], 0.5);
    assert_eq!(east.r[(1, 0)], 0.2);
    // The second agent keeps the defaults.
    assert_eq!(p.agents()[1].barriers[0].phi, vec![0.4, 0.4]);
}
