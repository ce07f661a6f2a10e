//! Probes for what the replay's browser test needs (Chromium, Node.js and
//! the Playwright driver of `tests/browser`), so that where one is missing
//! `cargo test` lists the test as ignored instead of passing it unrun.
//!
//! `DSMPC_REQUIRE_BROWSER=1` (set by `.ci/run`) turns the probe off: the
//! test then runs and fails with the reason, so CI cannot skip it quietly.

use std::env;
use std::path::{Path, PathBuf};

fn main() {
    println!("cargo::rustc-check-cfg=cfg(dsmpc_no_browser)");
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=DSMPC_REQUIRE_BROWSER");
    println!("cargo::rerun-if-env-changed=CHROMIUM");
    println!("cargo::rerun-if-env-changed=PATH");
    let required = env::var_os("DSMPC_REQUIRE_BROWSER").is_some_and(|v| v == "1");
    if let Some(why) = missing() {
        if required {
            println!("cargo::warning=DSMPC_REQUIRE_BROWSER=1 but {why}: the browser test will fail");
        } else {
            println!("cargo::rustc-cfg=dsmpc_no_browser");
            println!("cargo::warning=the replay's browser test is ignored: {why}");
        }
    }
}

/// What the browser test lacks, if anything. Each probe also tells cargo
/// what to watch, so that installing the tool later runs the probe again.
fn missing() -> Option<String> {
    let chromium = env::var_os("CHROMIUM").map_or_else(|| PathBuf::from("/usr/bin/chromium"), PathBuf::from);
    if !watch_file(&chromium) {
        return Some(format!(
            "no Chromium at {} (install Debian's `chromium` or set CHROMIUM)",
            chromium.display()
        ));
    }
    let path = env::var_os("PATH").unwrap_or_default();
    let dirs: Vec<PathBuf> = env::split_paths(&path).collect();
    match dirs.iter().map(|d| d.join("node")).find(|n| n.is_file()) {
        Some(node) => println!("cargo::rerun-if-changed={}", node.display()),
        None => {
            dirs.iter().filter(|d| d.is_dir()).for_each(|d| watch_dir(d));
            return Some("no `node` on PATH".into());
        }
    }
    let driver = Path::new(&env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default())
        .join("browser/node_modules/playwright-core/package.json");
    if !watch_file(&driver) {
        return Some("playwright-core is not installed (run `npm ci --prefix tests/browser`)".into());
    }
    None
}

/// Whether `file` exists; cargo watches it, or, where it is missing, the
/// nearest directory above it that exists (a file added there reruns the
/// probe; watching a missing path would rerun it on every build). Never the
/// file system's root, which cargo would scan whole.
fn watch_file(file: &Path) -> bool {
    if file.exists() {
        println!("cargo::rerun-if-changed={}", file.display());
        return true;
    }
    let dir = file.ancestors().skip(1).take(3).find(|d| d.is_dir());
    if let Some(dir) = dir.filter(|d| d.parent().is_some() && !d.as_os_str().is_empty()) {
        watch_dir(dir);
    }
    false
}

fn watch_dir(dir: &Path) {
    println!("cargo::rerun-if-changed={}", dir.display());
}
