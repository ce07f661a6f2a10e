//! The replay page of paper-3v in a real browser: headless Chromium, driven
//! by `tests/browser/replay.mjs` (Playwright), moves the slider, checks that
//! the agents move on screen and that the page logged no error and made no
//! request, plays it and saves a screenshot.
//!
//! Needs Chromium (`/usr/bin/chromium`, or `CHROMIUM`), Node.js and
//! `npm ci --prefix tests/browser`; `.ci/run` installs Chromium (apt) and
//! playwright-core (`npm ci`) and relies on the machine's Node.js. Where one
//! is missing, the build script (`tests/build.rs`) says which in a warning
//! and the test is listed as ignored; with `DSMPC_REQUIRE_BROWSER=1` (as
//! `.ci/run` sets it) it runs and fails with the reason instead.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The browser run's time bound.
const DEADLINE: Duration = Duration::from_secs(180);

/// What the browser test needs and is missing, if anything.
fn missing(chromium: &Path, browser_dir: &Path) -> Option<String> {
    if !chromium.exists() {
        return Some(format!(
            "no Chromium at {} (install Debian's `chromium` or set CHROMIUM)",
            chromium.display()
        ));
    }
    let node = Command::new("node").arg("--version").output();
    if !node.is_ok_and(|o| o.status.success()) {
        return Some("no `node` on PATH".into());
    }
    if !browser_dir.join("node_modules/playwright-core").exists() {
        return Some(format!(
            "playwright-core is not installed (run `npm ci --prefix {}`)",
            browser_dir.display()
        ));
    }
    None
}

#[test]
#[cfg_attr(
    dsmpc_no_browser,
    ignore = "needs Chromium, Node.js and tests/browser's playwright-core (the build's warning says which is missing)"
)]
fn the_replay_of_paper_3v_plays_in_chromium() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let browser_dir = root.join("browser");
    let chromium = std::env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    if let Some(why) = missing(&chromium, &browser_dir) {
        panic!("the replay browser test cannot run: {why}");
    }
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay-paper-3v");
    let problem = common::scenario("paper-3v.toml");
    let (_, metrics) = dsmpc::run_and_write(&problem, dsmpc::Method::Dsmpc, &Default::default(), &out).unwrap();
    assert_eq!(metrics.status, dsmpc::RunStatus::Solved);
    let page = out.join("replay.html");
    let screenshot = out.join("replay.png");
    let mut child = Command::new("node")
        .arg(browser_dir.join("replay.mjs"))
        .args([&page, &screenshot])
        .env("CHROMIUM", &chromium)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > DEADLINE {
            child.kill().ok();
            child.wait().ok();
            panic!("the browser run took more than {DEADLINE:?}; stopped it");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let output = child.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr),
    );
    assert!(
        output.status.success(),
        "the replay failed in Chromium:\n{stderr}\n{stdout}"
    );
    println!("{stdout}screenshot: {}", screenshot.display());
    assert!(
        std::fs::metadata(&screenshot).unwrap().len() > 10_000,
        "empty screenshot"
    );
}
