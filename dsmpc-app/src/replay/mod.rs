//! `replay.html`: one self-contained page that plays a run back (data,
//! script and styles inline; no network). The page itself is
//! `replay.html` beside this file; the run's data go into it as JSON.

mod data;

use data::ReplayData;
use dsmpc_runtime::{Metrics, Problem, Run};
use std::io;
use std::path::Path;

/// The page, with `/*DSMPC_DATA*/null` where the run's data go.
const PAGE: &str = include_str!("replay.html");
const DATA_SLOT: &str = "/*DSMPC_DATA*/null";

/// Writes the replay page of `run` to `path`.
pub fn write_replay(path: &Path, problem: &Problem, run: &Run, metrics: &Metrics) -> io::Result<()> {
    let data = ReplayData::new(problem, run, metrics);
    let json = serde_json::to_string(&data).map_err(io::Error::other)?;
    std::fs::write(path, PAGE.replacen(DATA_SLOT, &script_safe(&json), 1))
}

/// One run of an index page: its page (relative to the index) and what it shows.
pub struct IndexEntry {
    /// Link to the run's replay page.
    pub href: String,
    /// The run's name.
    pub name: String,
    /// Its one-line summary.
    pub summary: String,
}

/// Writes an index page linking the replays of a table or zoo.
pub fn write_index(path: &Path, title: &str, entries: &[IndexEntry]) -> io::Result<()> {
    let rows: String = entries
        .iter()
        .map(|e| {
            format!(
                "<li><a href=\"{}\">{}</a><br><span>{}</span></li>\n",
                html_escape(&e.href),
                html_escape(&e.name),
                html_escape(&e.summary)
            )
        })
        .collect();
    let page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n\
         <style>body{{font:14px system-ui,sans-serif;margin:2em;max-width:70em}}li{{margin:.6em 0}}\
         span{{color:#555}}</style></head>\n<body><h1>{t}</h1>\n<ul>\n{rows}</ul></body></html>\n",
        t = html_escape(title)
    );
    std::fs::write(path, page)
}

/// JSON that cannot end the `<script>` element it sits in.
fn script_safe(json: &str) -> String {
    json.replace("</", "<\\/")
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_has_one_data_slot() {
        assert_eq!(PAGE.matches(DATA_SLOT).count(), 1);
    }

    #[test]
    fn names_cannot_close_the_script() {
        assert_eq!(script_safe(r#"{"name":"</script><b>"}"#), r#"{"name":"<\/script><b>"}"#);
        assert_eq!(html_escape("a<b>&\"c\""), "a&lt;b&gt;&amp;&quot;c&quot;");
    }
}
