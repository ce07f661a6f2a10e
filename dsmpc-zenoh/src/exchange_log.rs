//! What a process's exchange logs, bounded whatever arrives: anyone on the
//! network can send messages this process rejects, so rejections are
//! counted by kind and only the first [`SAMPLED`] of each kind are kept as
//! lines, each naming its key escaped (no line breaks of the sender's) and
//! cut to [`KEY_CHARS`] characters; rejections are also counted per key,
//! for the first [`KEYS_COUNTED`] keys (the rest together), so that the
//! log says where a flood came from. Events of the run itself (a report
//! that did not come, an agent lost) are bounded by the run and kept in full.

use std::collections::BTreeMap;

/// Lines kept of each kind of rejected message; the rest are counted.
pub const SAMPLED: usize = 50;

/// Characters of a rejected message's key kept in its line.
pub const KEY_CHARS: usize = 120;

/// Keys whose rejections are counted one by one; the others' together.
pub const KEYS_COUNTED: usize = 32;

/// A rejected message's kind, as its line and the closing count name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rejected {
    /// Not a key of this run, or malformed.
    Invalid,
    /// Well-formed, but naming another agent than its key: a forgery, kept
    /// apart so that no flood of garbage hides it.
    Forged,
    /// Of a round too far ahead.
    TooFarAhead,
    /// Of a round already over.
    Late,
    /// A second message of one agent, kind and round, the same as the first.
    SecondCopy,
    /// A second message of one agent, kind and round that differs from the
    /// first: someone else speaks under that agent's key, or its sender is
    /// faulty. A security event, kept apart from the harmless copies.
    Conflicting,
}

impl Rejected {
    fn name(self) -> &'static str {
        match self {
            Rejected::Invalid => "rejected messages",
            Rejected::Forged => "forged messages",
            Rejected::TooFarAhead => "messages too far ahead",
            Rejected::Late => "late messages",
            Rejected::SecondCopy => "second copies",
            Rejected::Conflicting => "conflicting copies",
        }
    }
}

/// The log of one process's exchange.
#[derive(Debug, Default)]
pub struct ExchangeLog {
    lines: Vec<String>,
    rejected: BTreeMap<Rejected, usize>,
    /// Rejections per key (as shown in lines), and of all other keys.
    by_key: BTreeMap<String, usize>,
    other_keys: usize,
}

impl ExchangeLog {
    /// An event of the run, kept in full.
    pub fn event(&mut self, line: String) {
        self.lines.push(line);
    }

    /// A message rejected at `step` under `key`, of `kind`, for `why`: kept as
    /// a line while fewer than [`SAMPLED`] of its kind were, counted always.
    pub fn rejected(&mut self, step: usize, kind: Rejected, key: &str, why: &str) {
        let count = self.rejected.entry(kind).or_default();
        *count += 1;
        let sampled = *count <= SAMPLED;
        let key = shown(key);
        if sampled {
            self.lines.push(format!("step {step}: {} on {key}: {why}", kind.name()));
        }
        let room = self.by_key.len() < KEYS_COUNTED;
        match self.by_key.get_mut(&key) {
            Some(n) => *n += 1,
            None if room => {
                self.by_key.insert(key, 1);
            }
            None => self.other_keys += 1,
        }
    }

    /// Every line, with a count of each kind of rejection that had more
    /// than its sample.
    pub fn finish(mut self) -> Vec<String> {
        for (kind, count) in &self.rejected {
            if *count > SAMPLED {
                self.lines
                    .push(format!("{count} {} in all (the first {SAMPLED} logged)", kind.name()));
            }
        }
        if !self.by_key.is_empty() {
            let mut keys: Vec<(&String, &usize)> = self.by_key.iter().collect();
            keys.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
            let mut counts: Vec<String> = keys.iter().map(|(k, n)| format!("{k}: {n}")).collect();
            if self.other_keys > 0 {
                counts.push(format!("other keys: {}", self.other_keys));
            }
            self.lines.push(format!("rejected per key: {}", counts.join(", ")));
        }
        self.lines
    }
}

/// `key` as a log line can hold it: escaped as a Rust string literal, at most
/// [`KEY_CHARS`] characters of it.
fn shown(key: &str) -> String {
    let cut: String = key.chars().take(KEY_CHARS).collect();
    let more = if cut.len() < key.len() { "..." } else { "" };
    format!("{cut:?}{more}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flood_of_long_keys_keeps_a_sample_and_a_count() {
        let mut log = ExchangeLog::default();
        let key = format!("dsmpc/run/plan/1\nstep 3: agent `2` lost{}", "x".repeat(60_000));
        for step in 0..2_000 {
            log.rejected(step, Rejected::Invalid, &key, "not a key of this run");
        }
        log.rejected(7, Rejected::Late, "dsmpc/run/plan/1", "of step 6");
        let lines = log.finish();
        assert_eq!(lines.len(), SAMPLED + 1 + 1 + 1);
        assert!(
            lines.iter().all(|l| !l.contains('\n') && l.len() < 300),
            "{:?}",
            lines[0]
        );
        assert!(lines[0].starts_with("step 0: rejected messages on \"dsmpc/run/plan/1\\nstep 3"));
        assert!(lines.contains(&"2000 rejected messages in all (the first 50 logged)".to_string()));
        assert!(lines.contains(&"step 7: late messages on \"dsmpc/run/plan/1\": of step 6".to_string()));
        let per_key = lines.last().unwrap();
        assert!(
            per_key.starts_with("rejected per key: \"dsmpc/run/plan/1\\nstep 3"),
            "{per_key}"
        );
        assert!(per_key.ends_with("...: 2000, \"dsmpc/run/plan/1\": 1"), "{per_key}");
    }

    #[test]
    fn keys_beyond_the_counted_are_counted_together() {
        let mut log = ExchangeLog::default();
        for k in 0..KEYS_COUNTED + 10 {
            log.rejected(0, Rejected::Invalid, &format!("key/{k}"), "not a key of this run");
        }
        let per_key = log.finish().pop().unwrap();
        assert_eq!(per_key.matches("\"key/").count(), KEYS_COUNTED);
        assert!(per_key.ends_with("other keys: 10"), "{per_key}");
    }
}
