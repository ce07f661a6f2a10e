//! What a replay page carries (without a browser): the data embedded in
//! `replay.html` match the run it replays, for a run that stops infeasible,
//! one that falls back, and controllers with and without a horizon.

mod common;

use dsmpc::{Method, OnInfeasible, RunSettings};
use serde_json::Value;

/// Runs `controller` on `problem`, writes the page and returns its data.
fn page_data(name: &str, problem: &dsmpc::Problem, controller: Method, settings: &RunSettings) -> Value {
    let out = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("replay-page-{name}"));
    dsmpc::run_and_write(problem, controller, settings, &out).unwrap();
    let page = std::fs::read_to_string(out.join("replay.html")).unwrap();
    assert!(
        !page.contains("http://") && !page.contains("https://"),
        "the page names a network address"
    );
    let start = page.find("const DATA = ").unwrap() + "const DATA = ".len();
    let end = start + page[start..].find(";\n").unwrap();
    serde_json::from_str(&page[start..end]).unwrap()
}

fn len(v: &Value) -> usize {
    v.as_array().unwrap().len()
}

#[test]
fn an_infeasible_run_is_marked_where_it_stopped() {
    let problem = common::with(common::scenario("paper-3v.toml"), 3, 0.1);
    let data = page_data("tp3", &problem, Method::Dsmpc, &RunSettings::paper());
    assert_eq!(data["steps"], 65);
    assert_eq!(data["axes"], serde_json::json!(["px", "py"]));
    assert_eq!(len(&data["agents"]), 3);
    for agent in data["agents"].as_array().unwrap() {
        assert_eq!(len(&agent["positions"]), 66 * 2);
        assert_eq!(len(&agent["inputs"]), 65 * 2);
        assert_eq!(len(&agent["horizons"]), 65);
        assert!(agent["horizons"].as_array().unwrap().iter().all(|h| len(h) == 4 * 2));
        let barrier = &agent["barriers"][0];
        assert_eq!(
            (barrier["label"].as_str(), barrier["levels"].as_u64()),
            (Some("obstacle"), Some(3))
        );
        assert_eq!(len(&barrier["psi"]), 65 * 3);
    }
    // The horizon starts where the agent is.
    let first = &data["agents"][1];
    assert_eq!(first["horizons"][10][0], first["positions"][20]);
    assert_eq!(len(&data["formation_error"]), 66);
    assert_eq!(len(&data["solve_ms"]), 65);
    let events = data["events"].as_array().unwrap();
    let stop = events.iter().find(|e| e["kind"] == "infeasible").unwrap();
    assert_eq!((stop["step"].as_u64(), stop["agent"].as_str()), (Some(65), Some("2")));
    assert!(stop["text"].as_str().unwrap().contains("DHCBF"), "{stop}");
    assert_eq!(len(&data["leaders"][0]["positions"]), 66 * 2);
    assert_eq!(data["obstacles"][0]["kind"], "circle");
}

#[test]
fn fallbacks_are_events_and_failed_steps() {
    // Without backups: the shifted plan falls back at step 65.
    let problem = common::with(common::scenario("paper-3v.toml"), 3, 0.1).with_steps(70);
    let mut settings = RunSettings {
        on_infeasible: OnInfeasible::Fallback,
        ..RunSettings::default()
    };
    settings.iteration.backup_steps = 0;
    let data = page_data("fallback", &problem, Method::Dsmpc, &settings);
    assert_eq!(data["steps"], 70);
    let fallbacks: Vec<u64> = (data["events"].as_array().unwrap().iter())
        .filter(|e| e["kind"] == "fallback")
        .map(|e| e["step"].as_u64().unwrap())
        .collect();
    assert!(fallbacks.contains(&65), "{fallbacks:?}");
    for step in fallbacks {
        assert_eq!(data["status"][step as usize], 3, "step {step} is not marked failed");
    }
}

#[test]
fn one_step_controllers_have_no_horizons_and_the_centralised_one_has() {
    let problem = common::scenario("paper-3v.toml").with_steps(5);
    let filter = page_data("nc", &problem, Method::NcDhcbf, &RunSettings::default());
    assert!(filter["agents"]
        .as_array()
        .unwrap()
        .iter()
        .all(|a| len(&a["horizons"]) == 5 && a["horizons"][0] == serde_json::json!([])));
    let central = page_data("central", &problem, Method::Centralized, &RunSettings::default());
    assert!(central["agents"]
        .as_array()
        .unwrap()
        .iter()
        .all(|a| len(&a["horizons"][0]) == 6 * 2));
}
