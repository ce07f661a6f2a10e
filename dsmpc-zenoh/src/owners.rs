//! Who may speak for which agent. Authentication lets only the run's users
//! link, but a user could still publish under another agent's key, and a
//! forged estimate defeats the inter-agent guard. The owners file says
//! which agents each user runs (TOML, `user = ["agent", ...]`); every
//! process turns it into Zenoh access control: on a link authenticated as
//! a user, what arrives under the keys of agents that user does not own
//! (plan, estimate and ready messages and their deletes, alive and done
//! tokens) is dropped.

use dsmpc::Problem;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The agents (indices) of each user of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Owners {
    by_user: BTreeMap<String, Vec<usize>>,
}

/// What the access rules name a user by: its password login or its
/// certificate's common name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Subjects {
    Usernames,
    CertCommonNames,
}

/// The keys under which only an agent's owner may put messages ...
const PUTS: [&str; 3] = ["plan", "estimate", "ready"];
/// ... and declare liveliness tokens.
const TOKENS: [&str; 2] = ["alive", "done"];

impl Owners {
    /// Each user with its agents, as the launcher assigns them.
    pub fn new(by_user: BTreeMap<String, Vec<usize>>) -> Self {
        Owners { by_user }
    }

    /// Reads `file`: every agent of `problem` owned by exactly one user, and
    /// every user one of the credentials' `users`.
    pub fn read(file: &Path, problem: &Problem, users: &BTreeSet<String>) -> Result<Self, String> {
        let at = |message: String| format!("{}: {message}", file.display());
        let text = std::fs::read_to_string(file).map_err(|e| at(e.to_string()))?;
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| at(e.to_string()))?;
        let mut owner_of: BTreeMap<usize, &str> = BTreeMap::new();
        let mut by_user = BTreeMap::new();
        for (user, value) in &table {
            if !users.contains(user) {
                return Err(at(format!("user `{user}` is not in the credentials file")));
            }
            let names = (value.as_array())
                .and_then(|list| list.iter().map(|v| v.as_str()).collect::<Option<Vec<_>>>())
                .ok_or_else(|| at(format!("user `{user}`: expected a list of agent names")))?;
            let mut agents = Vec::new();
            for name in names {
                let i = (problem.agents().iter().position(|a| a.name == name))
                    .ok_or_else(|| at(format!("user `{user}`: no agent `{name}` in the scenario")))?;
                if let Some(other) = owner_of.insert(i, user) {
                    return Err(at(format!("agent `{name}` is owned by both `{other}` and `{user}`")));
                }
                agents.push(i);
            }
            by_user.insert(user.clone(), agents);
        }
        if let Some(a) = (0..problem.agents().len()).find(|i| !owner_of.contains_key(i)) {
            return Err(at(format!("agent `{}` has no owner", problem.agents()[a].name)));
        }
        Ok(Owners { by_user })
    }

    /// The users an owners file names (the run's users under mutual TLS,
    /// where no password file lists them).
    pub fn users_of(file: &Path) -> Result<BTreeSet<String>, String> {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let table: toml::Table = (text.parse()).map_err(|e: toml::de::Error| format!("{}: {e}", file.display()))?;
        Ok(table.keys().cloned().collect())
    }

    /// The agents `user` owns (none for a user the file does not name).
    pub fn of(&self, user: &str) -> &[usize] {
        self.by_user.get(user).map_or(&[], Vec::as_slice)
    }

    /// The file [`Owners::read`] reads, with the agents' names.
    pub fn to_toml(&self, problem: &Problem) -> String {
        let mut table = toml::Table::new();
        for (user, agents) in &self.by_user {
            let names = agents.iter().map(|&i| problem.agents()[i].name.clone().into());
            table.insert(user.clone(), toml::Value::Array(names.collect()));
        }
        table.to_string()
    }

    /// Zenoh's `access_control` for a run under `prefix` of `agents` agents.
    /// On a link authenticated as one of `users` (named as `subjects_by`
    /// says), publishing under the keys of agents it does not own is denied.
    /// With certificates both ends of every link are known, so the rules
    /// start from deny: each user may exchange under the run's prefix only,
    /// and a peer that is none of them (a certificate of another issuer that
    /// the connecting side's roots accept) may do nothing. With passwords
    /// the side that opens a link learns no user name, so the rules start
    /// from allow. A user the file does not name owns none.
    pub fn access_control(
        &self,
        prefix: &str,
        agents: usize,
        users: &BTreeSet<String>,
        subjects_by: Subjects,
    ) -> serde_json::Value {
        let (mut rules, mut subjects, mut policies) = (Vec::new(), Vec::new(), Vec::new());
        let default_deny = subjects_by == Subjects::CertCommonNames;
        if default_deny {
            rules.push(serde_json::json!({
                "id": "run",
                "messages": [
                    "put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                    "liveliness_token", "liveliness_query", "declare_liveliness_subscriber",
                ],
                "flows": ["ingress", "egress"],
                "permission": "allow",
                "key_exprs": [format!("{prefix}/**")],
            }));
        }
        for (n, user) in users.iter().enumerate() {
            let owned = self.of(user);
            let keys = |kinds: &[&str]| -> Vec<String> {
                (0..agents)
                    .filter(|i| !owned.contains(i))
                    .flat_map(|i| kinds.iter().map(move |kind| format!("{prefix}/{kind}/{i}")))
                    .collect()
            };
            let (puts, tokens) = (keys(&PUTS), keys(&TOKENS));
            let mut applied: Vec<String> = default_deny.then(|| "run".to_string()).into_iter().collect();
            if !puts.is_empty() {
                let (put_rule, token_rule) = (format!("puts-{n}"), format!("tokens-{n}"));
                // A delete under another agent's key is as much a forgery as a put.
                let writes = [
                    (&put_rule, vec!["put", "delete"], puts),
                    (&token_rule, vec!["liveliness_token"], tokens),
                ];
                for (id, messages, keys) in writes {
                    rules.push(serde_json::json!({
                        "id": id, "messages": messages, "flows": ["ingress"],
                        "permission": "deny", "key_exprs": keys,
                    }));
                }
                applied.extend([put_rule, token_rule]);
            }
            if applied.is_empty() {
                continue;
            }
            let by = match subjects_by {
                Subjects::Usernames => "usernames",
                Subjects::CertCommonNames => "cert_common_names",
            };
            let subject = format!("user-{n}");
            subjects.push(serde_json::json!({ "id": subject, by: [user] }));
            policies.push(serde_json::json!({ "rules": applied, "subjects": [subject] }));
        }
        serde_json::json!({
            "enabled": true,
            "default_permission": if default_deny { "deny" } else { "allow" },
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_3v() -> Problem {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-3v.toml");
        dsmpc::load_scenario(&file, &dsmpc::Catalog::built_in()).unwrap()
    }

    fn read(text: &str) -> Result<Owners, String> {
        static FILES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = FILES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let file = std::env::temp_dir().join(format!("dsmpc-owners-{}-{n}.toml", std::process::id()));
        std::fs::write(&file, text).unwrap();
        let users = ["a", "b", "c"].map(String::from).into_iter().collect();
        let result = Owners::read(&file, &paper_3v(), &users);
        let _ = std::fs::remove_file(&file);
        result.map_err(|e| e.split_once(": ").unwrap().1.to_string())
    }

    #[test]
    fn every_agent_has_one_owner_among_the_users() {
        let owners = read("a = [\"1\"]\nb = [\"3\", \"2\"]\n").unwrap();
        assert_eq!(
            (owners.of("a"), owners.of("b"), owners.of("c")),
            (&[0][..], &[2, 1][..], &[][..])
        );
        let cases = [
            (
                "a = [\"1\", \"2\", \"3\"]\nd = []\n",
                "user `d` is not in the credentials file",
            ),
            ("a = \"1\"\n", "user `a`: expected a list of agent names"),
            ("a = [\"1\", \"4\"]\n", "user `a`: no agent `4` in the scenario"),
            (
                "a = [\"1\", \"2\"]\nb = [\"2\", \"3\"]\n",
                "agent `2` is owned by both `a` and `b`",
            ),
            ("a = [\"1\", \"3\"]\n", "agent `2` has no owner"),
        ];
        for (text, message) in cases {
            assert_eq!(read(text), Err(message.to_string()), "{text}");
        }
        assert!(read("a = [").unwrap_err().contains("line 1"));
    }

    #[test]
    fn with_certificates_the_rules_start_from_deny_and_allow_the_run_to_its_users() {
        let owners = read("a = [\"1\"]\nb = [\"2\", \"3\"]\n").unwrap();
        let users = ["a", "b"].map(String::from).into_iter().collect();
        let acl = owners.access_control("run", 3, &users, Subjects::CertCommonNames);
        assert_eq!(acl["default_permission"], "deny");
        assert_eq!(acl["rules"][0]["id"], "run");
        assert_eq!(acl["rules"][0]["key_exprs"], serde_json::json!(["run/**"]));
        assert_eq!(
            acl["policies"][0],
            serde_json::json!({"rules": ["run", "puts-0", "tokens-0"], "subjects": ["user-0"]})
        );
        assert_eq!(
            acl["subjects"][1],
            serde_json::json!({"id": "user-1", "cert_common_names": ["b"]})
        );
        let mut config = zenoh::Config::default();
        config.insert_json5("access_control", &acl.to_string()).unwrap();
    }

    #[test]
    fn access_control_denies_each_user_the_keys_of_agents_it_does_not_own() {
        let owners = read("a = [\"1\"]\nb = [\"2\", \"3\"]\n").unwrap();
        let users = ["a", "b", "c"].map(String::from).into_iter().collect();
        let acl = owners.access_control("run", 3, &users, Subjects::Usernames);
        let keys_of = |rule: usize| -> Vec<String> {
            let keys = acl["rules"][rule]["key_exprs"].as_array().unwrap();
            keys.iter().map(|k| k.as_str().unwrap().to_string()).collect()
        };
        // a: puts and tokens of agents 1 and 2 (indices).
        assert_eq!(
            keys_of(0),
            [
                "run/plan/1",
                "run/estimate/1",
                "run/ready/1",
                "run/plan/2",
                "run/estimate/2",
                "run/ready/2"
            ]
        );
        assert_eq!(keys_of(1), ["run/alive/1", "run/done/1", "run/alive/2", "run/done/2"]);
        assert_eq!(keys_of(2), ["run/plan/0", "run/estimate/0", "run/ready/0"]);
        // c owns none: every agent's keys.
        assert_eq!(keys_of(4).len(), 9);
        assert_eq!(
            acl["policies"][2],
            serde_json::json!({"rules": ["puts-2", "tokens-2"], "subjects": ["user-2"]})
        );
        assert_eq!(
            acl["subjects"][2],
            serde_json::json!({"id": "user-2", "usernames": ["c"]})
        );
        // The configuration Zenoh accepts.
        let mut config = zenoh::Config::default();
        config.insert_json5("access_control", &acl.to_string()).unwrap();
    }
}
