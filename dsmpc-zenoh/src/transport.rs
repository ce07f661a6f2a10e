//! [`Exchange`] over Zenoh: each agent publishes its reports under
//! `<prefix>/plan/<agent>` and `<prefix>/estimate/<agent>`, and holds a
//! liveliness token `<prefix>/alive/<agent>` while it runs.
//!
//! A process subscribes to every agent's plan reports (a stop is decided by
//! all alike) and to the estimates of the agents its agents hear
//! (`dsmpc::heard_by`). It starts only when every agent's token is up (puts
//! made before a subscriber is known are lost, so the tokens, declared after
//! the subscribers, are the start barrier), and it closes only when every
//! agent has finished (a `<prefix>/done/<agent>` token each), so nobody
//! leaves while a peer still waits for its last report.
//!
//! A received message is checked before it is used: it must decode, be
//! published under the key of the agent it names, be of the round awaited
//! (one of the next [`AHEAD`] rounds is kept for its round, so a process
//! that fell behind catches up; an earlier one, a second copy (the first to
//! arrive is kept) or one further ahead is dropped), have the dimensions of
//! that agent and finite values. What is rejected, late or missing is
//! logged with the reason (rejections sampled and counted, so that no
//! sender can grow the log without bound: `exchange_log.rs`); a round
//! waits for its reports until its
//! deadline (a report missing then is a stale estimate), and an agent whose
//! token goes away is reported lost and no longer awaited.

use crate::exchange_log::{ExchangeLog, Rejected};
use crate::owners::{Owners, Subjects};
use crate::wire::{self, Message};
use dsmpc::{EstimateReport, Exchange, PlanReport, Problem};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::{Duration, Instant};
use zenoh::qos::CongestionControl;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Wait;

/// Where a process listens, whom it connects to, and how it proves who it is.
#[derive(Clone, Debug, Default)]
pub struct Endpoints {
    /// Zenoh endpoints to listen on, e.g. `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints of other processes to connect to.
    pub connect: Vec<String>,
    /// User/password authentication of every link (feature `auth`).
    pub credentials: Option<Credentials>,
}

/// Who this process is (`user`: its user name, or its certificate's
/// common name), how it proves it, the run's users that links are accepted
/// from, and which agents each of them may speak for.
#[derive(Clone, Debug)]
pub struct Credentials {
    pub user: String,
    pub proof: Proof,
    /// The run's users (of the password file, or of the owners file under TLS).
    pub users: BTreeSet<String>,
    pub owners: Owners,
}

/// How a process proves who it is.
#[derive(Clone, Debug)]
pub enum Proof {
    /// Zenoh's user/password (feature `auth`): this user's password and the
    /// file of every user's, which the accepting side checks against.
    Password {
        password: String,
        dictionary: std::path::PathBuf,
    },
    /// Mutual TLS (feature `tls`): a directory of `dsmpc-agent certs` with
    /// the run's CA and this host's certificate and key.
    Certificate { dir: std::path::PathBuf },
}

/// What the transport needs to know besides the problem.
#[derive(Clone, Debug)]
pub struct Link {
    pub endpoints: Endpoints,
    /// Key prefix of this run: processes of other runs do not hear it.
    pub prefix: String,
    /// How long a round waits for its reports.
    pub deadline: Duration,
    /// How long the start waits for every agent to come up.
    pub start_timeout: Duration,
    /// How long a silent peer's links live (Zenoh's lease).
    pub lease: Duration,
    /// The most stages a commitment holds (a plan with its longest backup
    /// tail): a longer one is rejected, so that a valid-looking report
    /// cannot be of any size.
    pub commitment_stages: usize,
}

/// What arrives from the network, in one queue.
enum Event {
    Data {
        key: String,
        bytes: Vec<u8>,
    },
    /// A payload longer than any report of the run: dropped on arrival,
    /// so that a flood of large payloads is not queued.
    TooLong {
        key: String,
        len: usize,
    },
    Alive {
        key: String,
        up: bool,
    },
}

/// Why a process could not join its run.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("{0}")]
    Config(String),
    #[error("agents {0} did not come up within {1:?}")]
    Start(String, Duration),
}

fn zenoh_error(e: impl std::fmt::Display) -> TransportError {
    TransportError::Zenoh(e.to_string())
}

/// A process's Zenoh session and what it has heard.
pub struct ZenohExchange<'p> {
    problem: &'p Problem,
    link: Link,
    session: zenoh::Session,
    events: Receiver<Event>,
    /// Kept alive for the run: dropping them undeclares them.
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _tokens: Vec<zenoh::liveliness::LivelinessToken>,
    local: Vec<usize>,
    /// Every agent this process does not run, and those whose estimates it hears.
    others: BTreeSet<usize>,
    heard: BTreeSet<usize>,
    /// Messages of rounds not yet awaited, by (kind, step, agent).
    early: BTreeMap<(u8, usize, usize), Message>,
    /// Agents whose token went away (and has not come again).
    lost: BTreeSet<usize>,
    /// The latest round each other agent has been heard in (valid reports
    /// only; beyond the [`AHEAD`] rounds kept only under authentication,
    /// where nobody else can publish under its key).
    newest: BTreeMap<usize, usize>,
    /// Agents that have gone on past the rounds this process is in.
    gone_on: BTreeSet<usize>,
    /// Agents that have finished the run.
    done: BTreeSet<usize>,
    /// The round in which each finished agent's `done` token came.
    finished_at: BTreeMap<usize, usize>,
    /// Finished agents no longer awaited.
    unawaited: BTreeSet<usize>,
    /// What was rejected, late, missing or lost (`exchange_log.rs`).
    log: ExchangeLog,
}

/// How many rounds ahead a kept message may be. Peers that hear each other
/// in time are at most a round apart; a process that stalled (or whose
/// messages were late) finds the others up to (stall / deadline) rounds
/// ahead, and with their messages of those rounds kept it runs through them
/// without waiting and catches up. Bounded, so that nobody can fill this
/// process's memory: at most `AHEAD` rounds of two messages per agent.
const AHEAD: usize = 32;

const PLAN: u8 = 0;
const ESTIMATE: u8 = 1;

impl<'p> ZenohExchange<'p> {
    /// Opens the session, subscribes, raises the local agents' tokens and
    /// waits until every agent of the problem is up.
    pub fn join(problem: &'p Problem, local: Vec<usize>, link: Link) -> Result<Self, TransportError> {
        let longest = longest_report(problem, link.commitment_stages);
        let config = config(&link, problem.agents().len(), longest)?;
        let session = zenoh::open(config).wait().map_err(zenoh_error)?;
        let (tx, events) = channel();
        let heard: BTreeSet<usize> = dsmpc::heard_by(problem, &local).into_iter().collect();
        let mut subscribers = Vec::new();
        let data = |tx: &Sender<Event>| {
            let tx = tx.clone();
            move |sample: Sample| {
                let key = sample.key_expr().as_str().to_string();
                let len = sample.payload().len();
                let _ = tx.send(match len > longest {
                    true => Event::TooLong { key, len },
                    false => Event::Data {
                        key,
                        bytes: sample.payload().to_bytes().into_owned(),
                    },
                });
            }
        };
        let prefix = &link.prefix;
        subscribers.push(
            (session.declare_subscriber(format!("{prefix}/plan/*")))
                .callback(data(&tx))
                .wait()
                .map_err(zenoh_error)?,
        );
        for &j in &heard {
            subscribers.push(
                (session.declare_subscriber(format!("{prefix}/estimate/{j}")))
                    .callback(data(&tx))
                    .wait()
                    .map_err(zenoh_error)?,
            );
        }
        // Declared last: a peer that hears on it has our other subscriptions too.
        subscribers.push(
            (session.declare_subscriber(format!("{prefix}/ready/*")))
                .callback(data(&tx))
                .wait()
                .map_err(zenoh_error)?,
        );
        for kind in ["alive", "done"] {
            let tokens = tx.clone();
            subscribers.push(
                (session.liveliness().declare_subscriber(format!("{prefix}/{kind}/*")))
                    .history(true)
                    .callback(move |sample: Sample| {
                        let _ = tokens.send(Event::Alive {
                            key: sample.key_expr().as_str().to_string(),
                            up: sample.kind() == SampleKind::Put,
                        });
                    })
                    .wait()
                    .map_err(zenoh_error)?,
            );
        }
        let tokens = (local.iter())
            .map(|i| session.liveliness().declare_token(format!("{prefix}/alive/{i}")).wait())
            .collect::<Result<Vec<_>, _>>()
            .map_err(zenoh_error)?;
        let mut exchange = ZenohExchange {
            problem,
            link,
            session,
            events,
            _subscribers: subscribers,
            _tokens: tokens,
            others: (0..problem.agents().len()).filter(|i| !local.contains(i)).collect(),
            local,
            heard,
            early: BTreeMap::new(),
            lost: BTreeSet::new(),
            newest: BTreeMap::new(),
            gone_on: BTreeSet::new(),
            done: BTreeSet::new(),
            finished_at: BTreeMap::new(),
            unawaited: BTreeSet::new(),
            log: ExchangeLog::default(),
        };
        exchange.await_everyone()?;
        exchange.handshake()?;
        Ok(exchange)
    }

    /// After the tokens: every agent says `ready` (with whether it has heard
    /// every other agent) every 20 ms until every other agent has said it
    /// heard everyone. Then every route of the run carries messages (a put
    /// is lost while its subscriber is not yet known where it is made).
    fn handshake(&mut self) -> Result<(), TransportError> {
        let others = self.others.clone();
        let (mut heard, mut heard_all) = (BTreeSet::new(), BTreeSet::new());
        let until = Instant::now() + self.link.start_timeout;
        loop {
            let flag = u8::from(heard.len() == others.len());
            for &i in &self.local {
                let key = format!("{}/ready/{i}", self.link.prefix);
                let put = self.session.put(key, vec![flag]).express(true);
                put.congestion_control(CongestionControl::Block)
                    .wait()
                    .map_err(zenoh_error)?;
            }
            if flag == 1 && heard_all.len() == others.len() {
                return Ok(());
            }
            let tick = Instant::now() + Duration::from_millis(20);
            while let Ok(event) = self.events.recv_timeout(tick.saturating_duration_since(Instant::now())) {
                match event {
                    Event::Data { key, bytes } => match self.agent_of(&key, "ready") {
                        Some(j) if others.contains(&j) => {
                            heard.insert(j);
                            if bytes == [1] {
                                heard_all.insert(j);
                            }
                        }
                        Some(_) => {}
                        // A faster peer's first report: checked, kept for its round.
                        None => self.receive(None, key, bytes, &mut BTreeMap::new()),
                    },
                    Event::TooLong { key, len } => self.too_long(0, &key, len),
                    Event::Alive { key, up } => self.token(&key, up, 0),
                }
            }
            if Instant::now() > until {
                let missing: Vec<String> = (others.difference(&heard_all))
                    .map(|&i| format!("`{}`", self.problem.agents()[i].name))
                    .collect();
                return Err(TransportError::Start(missing.join(", "), self.link.start_timeout));
            }
        }
    }

    /// The start barrier: every agent's token seen.
    fn await_everyone(&mut self) -> Result<(), TransportError> {
        let n = self.problem.agents().len();
        let mut up: BTreeSet<usize> = self.local.iter().copied().collect();
        let until = Instant::now() + self.link.start_timeout;
        while up.len() < n {
            let left = until.saturating_duration_since(Instant::now());
            match self.events.recv_timeout(left) {
                Ok(Event::Alive { key, up: true }) => {
                    if let Some(i) = self.agent_of(&key, "alive") {
                        up.insert(i);
                    }
                    self.token(&key, true, 0);
                }
                Ok(Event::Alive { .. }) => {}
                // A faster peer's first messages: checked, kept for their round.
                Ok(Event::Data { key, bytes }) => self.receive(None, key, bytes, &mut BTreeMap::new()),
                Ok(Event::TooLong { key, len }) => self.too_long(0, &key, len),
                Err(_) => {
                    let missing: Vec<String> = (0..n)
                        .filter(|i| !up.contains(i))
                        .map(|i| format!("`{}`", self.problem.agents()[i].name))
                        .collect();
                    return Err(TransportError::Start(missing.join(", "), self.link.start_timeout));
                }
            }
        }
        Ok(())
    }

    /// Notes an agent's token coming or going: `done` when it has finished,
    /// lost when its `alive` token goes before that, back when it comes again.
    fn token(&mut self, key: &str, up: bool, step: usize) {
        if let (Some(j), true) = (self.agent_of(key, "done"), up) {
            if self.done.insert(j) {
                self.finished_at.insert(j, step);
            }
        }
        if let Some(j) = self.agent_of(key, "alive") {
            if !up && !self.done.contains(&j) && self.lost.insert(j) {
                let agent = &self.problem.agents()[j].name;
                self.log.event(format!(
                    "step {step}: agent `{agent}` lost (its process left the network)"
                ));
            }
            if up {
                self.back(j, step, "its token came again");
            }
        }
    }

    /// A lost agent heard of again: awaited from now on.
    fn back(&mut self, j: usize, step: usize, how: &str) {
        if self.lost.remove(&j) {
            let agent = &self.problem.agents()[j].name;
            self.log
                .event(format!("step {step}: agent `{agent}` back ({how}): awaited again"));
        }
    }

    /// The agent index at the end of `key` under `<prefix>/<kind>/`.
    fn agent_of(&self, key: &str, kind: &str) -> Option<usize> {
        let rest = key.strip_prefix(&self.link.prefix)?.strip_prefix('/')?;
        let index = rest.strip_prefix(kind)?.strip_prefix('/')?;
        agent_index(index).filter(|&i| i < self.problem.agents().len())
    }

    fn publish(&mut self, kind: &str, agent: usize, message: &Message) {
        let key = format!("{}/{kind}/{agent}", self.link.prefix);
        // Express: sent at once, not held back for batching (a round waits for it).
        let put = self.session.put(key, wire::encode(message)).express(true);
        if let Err(e) = put.congestion_control(CongestionControl::Block).wait() {
            self.log
                .event(format!("could not publish {kind} of agent {agent}: {e}"));
        }
    }

    /// A message that names `agent` and has the shape of its reports, or
    /// what kind of rejection it is and why.
    fn check(&self, message: &Message, from_key: usize) -> Result<(), (Rejected, String)> {
        let agent = message.agent();
        if agent != from_key {
            let why = format!("names agent {agent} but was published under agent {from_key}'s key");
            return Err((Rejected::Forged, why));
        }
        let a = &self.problem.agents()[agent];
        let tp = self.problem.tuning().tp;
        let (values, expected): (Vec<&Vec<f64>>, Vec<usize>) = match message {
            Message::Plan { report, .. } if report.stop.is_some() => (Vec::new(), Vec::new()),
            Message::Plan { report, .. } => (vec![&report.terminal], vec![a.nx()]),
            Message::Estimate { report, .. } => (
                vec![&report.states, &report.inputs, &report.applied],
                vec![(tp + 1) * a.nx(), tp * a.nu(), a.nu()],
            ),
        };
        for (v, n) in values.iter().zip(expected) {
            if v.len() != n {
                return Err((
                    Rejected::Invalid,
                    format!("a vector of {} values where {n} belong", v.len()),
                ));
            }
        }
        // A commitment is positions, as many stages as it lasts.
        let dim = a.position_indices().len().max(1);
        let positions = match message {
            Message::Plan { report, .. } => &report.candidate,
            Message::Estimate { report, .. } => &report.commitment,
        };
        if positions.len() > self.link.commitment_stages * dim {
            let why = format!(
                "a commitment of {} values, more than the {} stages of a plan with its backup",
                positions.len(),
                self.link.commitment_stages
            );
            return Err((Rejected::Invalid, why));
        }
        if positions.len() % dim != 0 {
            let why = format!(
                "a commitment of {} values, not a whole number of {dim}-D positions",
                positions.len()
            );
            return Err((Rejected::Invalid, why));
        }
        if values
            .iter()
            .copied()
            .chain([positions])
            .any(|v| v.iter().any(|x| !x.is_finite()))
        {
            return Err((Rejected::Invalid, "non-finite values (NaN or infinite)".into()));
        }
        Ok(())
    }

    /// Publishes the local agents' `kind` messages of `step` and gathers the
    /// others' that are awaited: every agent's plans, the heard agents' estimates.
    fn swap(&mut self, kind: u8, step: usize, local: Vec<Message>) -> Vec<Message> {
        let name = if kind == PLAN { "plan" } else { "estimate" };
        for m in &local {
            self.publish(name, m.agent(), m);
        }
        let awaited = if kind == PLAN {
            self.others.clone()
        } else {
            self.heard.clone()
        };
        self.gather(kind, step, &awaited)
    }

    /// Waits for the `kind` messages of `step` from `awaited`, until the deadline.
    fn gather(&mut self, kind: u8, step: usize, awaited: &BTreeSet<usize>) -> Vec<Message> {
        let mut got: BTreeMap<usize, Message> = BTreeMap::new();
        let keys: Vec<_> = self
            .early
            .range((kind, step, 0)..(kind, step + 1, 0))
            .map(|(k, _)| *k)
            .collect();
        for k in keys {
            if let Some(m) = self.early.remove(&k) {
                got.insert(k.2, m);
            }
        }
        let until = Instant::now() + self.link.deadline;
        let name = if kind == PLAN { "plan" } else { "estimate" };
        // An agent whose `done` token came in an earlier round sends nothing
        // more: not awaited (in the round the token came its last reports,
        // sent before it, may still be on their way).
        let finished: Vec<usize> = (awaited.iter().copied())
            .filter(|j| self.finished_at.get(j).is_some_and(|&at| at < step) && !self.unawaited.contains(j))
            .collect();
        for j in finished {
            self.unawaited.insert(j);
            let agent = &self.problem.agents()[j].name;
            self.log.event(format!(
                "step {step}: agent `{agent}` has finished; not awaited any more"
            ));
        }
        // An agent heard in a round two or more ahead has gone on without
        // this process (which it awaits, so in step it is at most one round
        // ahead): its report of this round came and was dropped, or will
        // not come.
        let ahead = |this: &Self, j: &usize| this.newest.get(j).is_some_and(|&at| at >= step + 2);
        let gone = |this: &Self, j: &usize| this.lost.contains(j) || this.unawaited.contains(j) || ahead(this, j);
        loop {
            // Waits while a report is awaited, then takes in what has come
            // already (so that the reports of agents not awaited, lost or
            // gone on, are still heard, and the queue does not grow), both
            // until the deadline.
            let waiting = awaited.iter().any(|j| !got.contains_key(j) && !gone(self, j));
            let left = until.saturating_duration_since(Instant::now());
            let event = match waiting {
                true => self.events.recv_timeout(left).ok(),
                false if !left.is_zero() => self.events.try_recv().ok(),
                false => None,
            };
            let Some(event) = event else { break };
            match event {
                Event::Alive { key, up } => self.token(&key, up, step),
                Event::Data { key, bytes } => self.receive(Some((kind, step)), key, bytes, &mut got),
                Event::TooLong { key, len } => self.too_long(step, &key, len),
            }
        }
        for &j in awaited {
            let agent = &self.problem.agents()[j].name;
            let heard = got.contains_key(&j);
            if !heard && ahead(self, &j) && self.gone_on.insert(j) {
                let at = self.newest[&j];
                self.log.event(format!(
                    "step {step}: agent `{agent}` has gone on to step {at}: not awaited until this process catches up"
                ));
            }
            if heard && !ahead(self, &j) && self.gone_on.remove(&j) {
                self.log.event(format!("step {step}: caught up with agent `{agent}`"));
            }
        }
        let missing: Vec<usize> = (awaited.iter().copied())
            .filter(|j| !got.contains_key(j) && !gone(self, j))
            .collect();
        for j in &missing {
            let agent = &self.problem.agents()[*j].name;
            self.log.event(format!(
                "step {step}: no {name} report of agent `{agent}` within {:?}",
                self.link.deadline
            ));
        }
        got.into_values().collect()
    }

    fn too_long(&mut self, step: usize, key: &str, len: usize) {
        let why = format!("a payload of {len} bytes, longer than any report of this run");
        self.log.rejected(step, Rejected::Invalid, key, &why);
    }

    /// One message from the network, checked: a report of the round
    /// awaited (`round`: its kind and step) into `got`, one of a later round
    /// into `early` (at most `AHEAD` rounds ahead, the first per kind,
    /// step and agent), anything else logged. Before the first round
    /// (`round` None) every valid report is kept for its round, so what
    /// the start barrier holds is bounded like the rounds' (no raw payloads).
    fn receive(&mut self, round: Option<(u8, usize)>, key: String, bytes: Vec<u8>, got: &mut BTreeMap<usize, Message>) {
        let step = round.map_or(0, |(_, step)| step);
        let (kind_of, from) = match (self.agent_of(&key, "plan"), self.agent_of(&key, "estimate")) {
            (Some(j), _) => (PLAN, j),
            (None, Some(j)) => (ESTIMATE, j),
            // The last handshake messages of slower peers.
            _ if self.agent_of(&key, "ready").is_some() => return,
            (None, None) => {
                self.log
                    .rejected(step, Rejected::Invalid, &key, "not a key of this run");
                return;
            }
        };
        if self.local.contains(&from) {
            // Our own report, back from the subscription to every plan.
            return;
        }
        let message = match wire::decode(&bytes) {
            Ok(m) => m,
            Err(e) => {
                self.log.rejected(step, Rejected::Invalid, &key, &e.to_string());
                return;
            }
        };
        if let Err((kind, why)) = self.check(&message, from) {
            self.log.rejected(step, kind, &key, &why);
            return;
        }
        let at = message.step();
        if at <= step + AHEAD || self.link.endpoints.credentials.is_some() {
            let newest = self.newest.entry(from).or_insert(at);
            *newest = at.max(*newest);
            // Zenoh does not always bring a token back to the process
            // whose links had closed; a report not late says as much.
            if round.is_some() && at >= step {
                self.back(from, step, &format!("a report of step {at}"));
            }
        }
        if at > step + AHEAD {
            self.log
                .rejected(step, Rejected::TooFarAhead, &key, &format!("of step {at}"));
            return;
        }
        let copy = match round {
            Some((kind, step)) if kind_of == kind && at == step => keep_first(got, from, message),
            Some((kind, step)) if at < step || (at == step && kind_of < kind) => {
                self.log.rejected(step, Rejected::Late, &key, &format!("of step {at}"));
                Copy::First
            }
            _ => keep_first(&mut self.early, (kind_of, at, from), message),
        };
        match copy {
            Copy::First => {}
            Copy::Same => self
                .log
                .rejected(step, Rejected::SecondCopy, &key, &format!("of step {at}")),
            Copy::Different => self.log.rejected(
                step,
                Rejected::Conflicting,
                &key,
                &format!("of step {at}, unlike the first: the first is kept"),
            ),
        }
    }
}

impl Exchange for ZenohExchange<'_> {
    fn plans(&mut self, step: usize, local: &[PlanReport]) -> Vec<PlanReport> {
        let sent = local.iter().map(|r| Message::Plan {
            step,
            report: r.clone(),
        });
        let got = self.swap(PLAN, step, sent.collect());
        (got.into_iter())
            .filter_map(|m| match m {
                Message::Plan { report, .. } => Some(report),
                Message::Estimate { .. } => None,
            })
            .collect()
    }

    fn estimates(&mut self, step: usize, local: &[EstimateReport]) -> Vec<EstimateReport> {
        let sent = local.iter().map(|r| Message::Estimate {
            step,
            report: r.clone(),
        });
        let got = self.swap(ESTIMATE, step, sent.collect());
        (got.into_iter())
            .filter_map(|m| match m {
                Message::Estimate { report, .. } => Some(report),
                Message::Plan { .. } => None,
            })
            .collect()
    }

    /// The end barrier: raises the local agents' `done` tokens and waits (at
    /// most the start timeout) for every agent's, then closes the session.
    fn close(&mut self) -> Vec<String> {
        let prefix = &self.link.prefix;
        let done: Vec<_> = (self.local.iter())
            .filter_map(|i| {
                self.session
                    .liveliness()
                    .declare_token(format!("{prefix}/done/{i}"))
                    .wait()
                    .ok()
            })
            .collect();
        self.done.extend(self.local.iter().copied());
        let (n, until) = (self.problem.agents().len(), Instant::now() + self.link.start_timeout);
        while self.done.len() + self.lost.len() < n {
            match self
                .events
                .recv_timeout(until.saturating_duration_since(Instant::now()))
            {
                Ok(Event::Alive { key, up }) => self.token(&key, up, usize::MAX),
                Ok(Event::Data { .. } | Event::TooLong { .. }) => {}
                Err(_) => {
                    let count = self.done.len();
                    self.log.event(format!(
                        "only {count} of {n} agents finished within {:?}",
                        self.link.start_timeout
                    ));
                    break;
                }
            }
        }
        drop(done);
        if let Err(e) = self.session.close().wait() {
            self.log.event(format!("closing the session: {e}"));
        }
        std::mem::take(&mut self.log).finish()
    }
}

/// The longest encoding a report of this run can have: the header, the
/// vectors of the longer report of the largest agent with its longest
/// commitment, and room for a stop's status.
fn longest_report(problem: &Problem, commitment_stages: usize) -> usize {
    let tp = problem.tuning().tp;
    let values = (problem.agents().iter())
        .map(|a| {
            let commitment = commitment_stages * a.position_indices().len().max(1);
            let estimate = (tp + 1) * a.nx() + tp * a.nu() + a.nu();
            commitment + estimate.max(a.nx())
        })
        .max()
        .unwrap_or(0);
    64 + 8 * values + 4096
}

/// Keeps the first message under `key`; says whether this one is a second copy.
/// Whether a message is the first of its agent, kind and round, or a copy
/// of it, the same or not.
enum Copy {
    First,
    Same,
    Different,
}

fn keep_first<K: Ord>(map: &mut BTreeMap<K, Message>, key: K, message: Message) -> Copy {
    match map.entry(key) {
        std::collections::btree_map::Entry::Occupied(first) if *first.get() == message => Copy::Same,
        std::collections::btree_map::Entry::Occupied(_) => Copy::Different,
        std::collections::btree_map::Entry::Vacant(slot) => {
            slot.insert(message);
            Copy::First
        }
    }
}

/// Peer mode on the given endpoints only: no multicast scouting, no wait
/// for it; messages longer than any report (`longest`, or one batch,
/// whichever is more) dropped by Zenoh as they are reassembled, before they
/// take memory; with credentials, authenticated links and the owners'
/// access control.
fn config(link: &Link, agents: usize, longest: usize) -> Result<zenoh::Config, TransportError> {
    let (endpoints, prefix) = (&link.endpoints, &link.prefix);
    let mut c = zenoh::Config::default();
    let list = |v: &[String]| serde_json::to_string(v).map_err(zenoh_error);
    let settings = [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", list(&endpoints.listen)?),
        ("connect/endpoints", list(&endpoints.connect)?),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/delay", "0".into()),
        ("transport/link/rx/max_message_size", longest.max(1 << 16).to_string()),
        ("transport/link/tx/lease", link.lease.as_millis().to_string()),
    ];
    for (key, value) in settings {
        c.insert_json5(key, &value).map_err(zenoh_error)?;
    }
    if let Some(cred) = &endpoints.credentials {
        let json = |v: &str| serde_json::to_string(v).map_err(zenoh_error);
        let path = |p: std::path::PathBuf| json(&p.to_string_lossy());
        let (settings, subjects) = match &cred.proof {
            Proof::Password { password, dictionary } => (
                vec![
                    ("transport/auth/usrpwd/user", json(&cred.user)?),
                    ("transport/auth/usrpwd/password", json(password)?),
                    ("transport/auth/usrpwd/dictionary_file", path(dictionary.clone())?),
                ],
                Subjects::Usernames,
            ),
            Proof::Certificate { dir } => {
                // QUIC only (TLS 1.3 with client certificates): a plain link
                // would be one nobody authenticated.
                let plain = endpoints
                    .listen
                    .iter()
                    .chain(&endpoints.connect)
                    .find(|e| !e.starts_with("quic/"));
                if let Some(e) = plain {
                    return Err(TransportError::Config(format!(
                        "with --tls every endpoint is a QUIC one (`quic/HOST:PORT`), not `{e}`"
                    )));
                }
                let (key, certificate) = (path(dir.join(crate::KEY))?, path(dir.join(crate::CERTIFICATE))?);
                let settings = vec![
                    ("transport/link/tls/root_ca_certificate", path(dir.join(crate::CA))?),
                    ("transport/link/tls/listen_private_key", key.clone()),
                    ("transport/link/tls/listen_certificate", certificate.clone()),
                    ("transport/link/tls/connect_private_key", key),
                    ("transport/link/tls/connect_certificate", certificate),
                    ("transport/link/tls/enable_mtls", "true".into()),
                    // Identity is the CA-signed common name, which the access
                    // rules bind; a peer's address is not part of it.
                    ("transport/link/tls/verify_name_on_connect", "false".into()),
                ];
                (settings, Subjects::CertCommonNames)
            }
        };
        for (key, value) in settings {
            c.insert_json5(key, &value).map_err(zenoh_error)?;
        }
        let acl = cred.owners.access_control(prefix, agents, &cred.users, subjects);
        c.insert_json5("access_control", &acl.to_string())
            .map_err(zenoh_error)?;
    }
    Ok(c)
}

/// `user`'s credentials from a `user:password` file, which is also the
/// dictionary of the users links are accepted from, with what each user
/// owns read from `owners` (see [`crate::owners`]); `local` must be `user`'s.
pub fn credentials(
    file: &std::path::Path,
    user: &str,
    owners: &std::path::Path,
    problem: &Problem,
    local: &[usize],
) -> Result<Credentials, String> {
    if !cfg!(feature = "auth") {
        return Err("authentication needs dsmpc-agent built with the `auth` feature".into());
    }
    let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
    // As Zenoh reads the dictionary: up to the first `:`, trimmed.
    let entries: BTreeMap<String, String> = (text.lines())
        .filter_map(|line| line.split_once(':'))
        .map(|(u, p)| (u.trim().to_string(), p.trim().to_string()))
        .collect();
    let password =
        (entries.get(user).cloned()).ok_or_else(|| format!("{}: no line `{user}:PASSWORD`", file.display()))?;
    let users: BTreeSet<String> = entries.into_keys().collect();
    let proof = Proof::Password {
        password,
        dictionary: file.to_path_buf(),
    };
    owning(user, proof, users, owners, problem, local)
}

/// A host's certificates (`dir`, from `dsmpc-agent certs`) for `user`, its
/// certificate's common name; the run's users are the owners file's.
pub fn tls_credentials(
    dir: &std::path::Path,
    user: &str,
    owners: &std::path::Path,
    problem: &Problem,
    local: &[usize],
) -> Result<Credentials, String> {
    if !cfg!(feature = "tls") {
        return Err("mutual TLS needs dsmpc-agent built with the `tls` feature".into());
    }
    for file in [crate::CA, crate::CERTIFICATE, crate::KEY] {
        let path = dir.join(file);
        if !path.is_file() {
            return Err(format!("--tls: no {} (made by `dsmpc-agent certs`)", path.display()));
        }
    }
    let users = Owners::users_of(owners)?;
    let proof = Proof::Certificate { dir: dir.to_path_buf() };
    owning(user, proof, users, owners, problem, local)
}

/// The credentials of `user`, who must own the process's agents `local`.
fn owning(
    user: &str,
    proof: Proof,
    users: BTreeSet<String>,
    owners: &std::path::Path,
    problem: &Problem,
    local: &[usize],
) -> Result<Credentials, String> {
    let owners = Owners::read(owners, problem, &users)?;
    if let Some(&i) = local.iter().find(|i| !owners.of(user).contains(i)) {
        return Err(format!(
            "--agents: user `{user}` does not own agent `{}` in the owners file",
            problem.agents()[i].name
        ));
    }
    Ok(Credentials {
        user: user.to_string(),
        proof,
        users,
        owners,
    })
}

/// An agent index in the one spelling the processes publish it in (`0`,
/// `17`): the access rules are written for exactly these keys, so `01` or
/// `+1`, which `str::parse` would read as agent 1, must not name an agent.
fn agent_index(text: &str) -> Option<usize> {
    let canonical = text == "0" || (text.starts_with(|c: char| matches!(c, '1'..='9')));
    let digits = text.bytes().all(|b| b.is_ascii_digit());
    (canonical && digits).then(|| text.parse().ok()).flatten()
}

#[cfg(test)]
mod tests {
    use super::agent_index;

    #[test]
    fn an_agent_index_has_one_spelling() {
        assert_eq!(agent_index("0"), Some(0));
        assert_eq!(agent_index("17"), Some(17));
        for other in [
            "01",
            "+1",
            "00",
            "-0",
            " 1",
            "1 ",
            "",
            "1e1",
            "0x1",
            "\u{661}",
            "99999999999999999999999",
        ] {
            assert_eq!(agent_index(other), None, "{other:?}");
        }
    }
}
