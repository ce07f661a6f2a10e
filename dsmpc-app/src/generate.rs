//! Scenario generators: `dsmpc gen swarm` writes a valid scenario file for
//! scale tests (a grid, ring or line formation following a leader through an
//! obstacle field).

use std::fmt::Write as _;

/// A small deterministic generator (SplitMix64), so a seed gives one file.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The shape of a generated formation, and who follows whom in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Formation {
    /// Rows of ceil(sqrt(N)) along the way: the first row follows the leader
    /// and its left neighbour, every other agent the agents left of it, ahead
    /// of it and ahead-right.
    #[default]
    Grid,
    /// A circle around the leader: each agent follows its two neighbours on
    /// the ring, every eighth agent the leader too.
    Ring,
    /// A single file along the way: each agent follows the two ahead of it
    /// (the first two the leader too).
    Line,
}

/// Parameters of a generated swarm.
#[derive(Clone, Debug)]
pub struct SwarmSpec {
    pub agents: usize,
    pub obstacles: usize,
    pub seed: u64,
    pub tp: usize,
    pub steps: usize,
    pub formation: Formation,
}

/// Each agent's offset from the leader, and whom it follows (`None`: the leader).
struct Layout {
    offsets: Vec<(f64, f64)>,
    sources: Vec<Vec<Option<usize>>>,
}

fn layout(formation: Formation, n: usize) -> Layout {
    let agent = |j: usize| Some(j);
    match formation {
        Formation::Grid => {
            let cols = (n as f64).sqrt().ceil() as usize;
            // Column c to the right, row r behind.
            let offsets = (0..n)
                .map(|i| ((i % cols) as f64 * SPACING, -((i / cols) as f64) * SPACING))
                .collect();
            let sources = (0..n)
                .map(|i| {
                    let (r, c) = (i / cols, i % cols);
                    let mut from = Vec::new();
                    if r == 0 {
                        from.push(None);
                    }
                    if c > 0 {
                        from.push(agent(i - 1));
                    }
                    if r > 0 {
                        from.push(agent(i - cols));
                        if c + 1 < cols {
                            from.push(agent(i - cols + 1));
                        }
                    }
                    from
                })
                .collect();
            Layout { offsets, sources }
        }
        Formation::Ring => {
            // Neighbours on the ring SPACING apart (at least 1 m from the leader).
            let radius = (n as f64 * SPACING / std::f64::consts::TAU).max(SPACING);
            let offsets = (0..n)
                .map(|i| {
                    let a = i as f64 / n as f64 * std::f64::consts::TAU;
                    (radius * a.cos(), radius * a.sin())
                })
                .collect();
            let sources = (0..n)
                .map(|i| {
                    let mut from: Vec<Option<usize>> = Vec::new();
                    if i % 8 == 0 {
                        from.push(None);
                    }
                    for j in [(i + n - 1) % n, (i + 1) % n] {
                        if j != i && !from.contains(&agent(j)) {
                            from.push(agent(j));
                        }
                    }
                    from
                })
                .collect();
            Layout { offsets, sources }
        }
        Formation::Line => {
            let offsets = (0..n).map(|i| (-((i + 1) as f64) * SPACING, 0.0)).collect();
            let sources = (0..n)
                .map(|i| {
                    let mut from = Vec::new();
                    if i < 2 {
                        from.push(None);
                    }
                    from.extend((i.saturating_sub(2)..i).map(agent));
                    from
                })
                .collect();
            Layout { offsets, sources }
        }
    }
}

/// Grid spacing of the formation (m) and the minimum inter-agent distance.
const SPACING: f64 = 1.0;
const MIN_DISTANCE: f64 = 0.3;
/// How far the leader travels (m) in the run, and how fast (m/s).
const TRAVEL: f64 = 12.0;
const SPEED: f64 = 0.3;

/// A formation of paper vehicles ([`Formation`]) following a moving leader
/// through a field of circular obstacles, each agent receiving from two or
/// three nearby agents (some from the leader), with inter-agent avoidance
/// between neighbours. Returns the scenario as TOML.
pub fn swarm(spec: &SwarmSpec) -> String {
    let n = spec.agents.max(1);
    let mut rng = Rng::new(spec.seed);
    let Layout { offsets, sources } = layout(spec.formation, n);
    let offset = |i: usize| offsets[i];
    // The formation's extent: obstacles go along the way, clear of its start and end.
    let range = |coordinate: fn(&(f64, f64)) -> f64| {
        (offsets.iter().map(coordinate)).fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v), h.max(v)))
    };
    let ((x_min, x_max), (y_min, y_max)) = (range(|o| o.0), range(|o| o.1));
    let width = x_max - x_min;

    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Generated by `dsmpc gen swarm --agents {} --obstacles {} --seed {}`.",
        spec.agents, spec.obstacles, spec.seed
    );
    let _ = writeln!(
        s,
        "name = \"swarm-{}-{}-{}\"\ndelta = 0.1\nsteps = {}\n",
        spec.agents, spec.obstacles, spec.seed, spec.steps
    );
    let _ = writeln!(s, "[controller]\ntp = {}\ngamma = 0.1\nlambda = 0.9\n", spec.tp);
    let _ = writeln!(
        s,
        "[defaults]\nmodel = \"paper_vehicle\"\nparams = {{ a = -3.0 }}\nstate_min = [-inf, -inf, -2.0, -2.0]\nstate_max = [inf, inf, 2.0, 2.0]\ninput_min = [-0.5, -0.5]\ninput_max = [0.5, 0.5]\nq = [1.0, 1.0, 1.0, 1.0]\nr = [1.0, 1.0]\nk = [[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]]\nphi = 0.5\n"
    );
    let _ = writeln!(s, "[avoidance]\ndistance = {MIN_DISTANCE}\nphi = 0.5\n");

    // Obstacles along the way, clear of the start and end of the formation.
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    let mut attempts = 0;
    while placed.len() < spec.obstacles && attempts < 100 * spec.obstacles.max(1) {
        attempts += 1;
        let r = rng.uniform(0.2, 0.4);
        let (cx, cy) = (
            rng.uniform(x_min + 2.0, x_max + TRAVEL - 2.0),
            rng.uniform(y_min, y_max + width),
        );
        let clear = placed
            .iter()
            .all(|&(x, y, q)| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() > r + q + 0.8);
        let off_grid = (0..n).all(|i| {
            let (ox, oy) = offset(i);
            ((ox - cx).powi(2) + (oy - cy).powi(2)).sqrt() > r + 0.5
                && ((ox + TRAVEL - cx).powi(2) + (oy - cy).powi(2)).sqrt() > r + 0.5
        });
        if clear && off_grid {
            placed.push((cx, cy, r));
        }
    }
    for (k, (cx, cy, r)) in placed.iter().enumerate() {
        let _ = writeln!(s, "[[obstacles]]\nname = \"o{k}\"\nbarrier = \"circle\"\nparams = {{ cx = {cx:.4}, cy = {cy:.4}, r = {r:.4} }}\n");
    }

    // Agents start in formation around the leader's start, at rest; each
    // avoids the obstacles within reach of its lane.
    for i in 0..n {
        let (ox, oy) = offset(i);
        let near: Vec<String> = placed
            .iter()
            .enumerate()
            .filter(|(_, (_, cy, r))| (cy - oy).abs() < r + 1.5)
            .map(|(k, _)| format!("\"o{k}\""))
            .collect();
        let _ = writeln!(
            s,
            "[[agents]]\nname = \"a{i}\"\nx0 = [{ox:.4}, {oy:.4}, 0.0, 0.0]\navoid = [{}]\n",
            near.join(", ")
        );
    }
    let end = TRAVEL / SPEED;
    let _ = writeln!(
        s,
        "[[leaders]]\nname = \"L\"\nwaypoints = [{{ t = 0.0, state = [0.0, 0.0, {SPEED}, 0.0] }}, {{ t = {end:.1}, state = [{TRAVEL}, 0.0, {SPEED}, 0.0] }}, {{ t = {:.1}, state = [{TRAVEL}, 0.0, 0.0, 0.0] }}]\n",
        end + 0.1
    );
    let edge = |s: &mut String, from: String, to: usize, d: (f64, f64)| {
        let _ = writeln!(
            s,
            "[[edges]]\nfrom = \"{from}\"\nto = \"a{to}\"\noffset = [{:.4}, {:.4}, 0.0, 0.0]\n",
            d.0, d.1
        );
    };
    for (i, from) in sources.iter().enumerate() {
        let (ox, oy) = offset(i);
        for j in from {
            match j {
                None => edge(&mut s, "L".into(), i, (ox, oy)),
                Some(j) => {
                    let (jx, jy) = offset(*j);
                    edge(&mut s, format!("a{j}"), i, (ox - jx, oy - jy));
                }
            }
        }
    }
    s
}

/// A random but valid scenario (seeded): 2-20 planar agents of a random
/// model, a random formation around a virtual leader's target, a random
/// graph in which every agent is reached from the leader (each agent
/// receives from the leader or from an earlier agent, plus up to two more
/// edges), 0-8 circular obstacles between the starts and the targets,
/// phi in (0, 1], Tp 2-10, gamma in [0, 1), inter-agent avoidance between
/// neighbours. Returns the scenario as TOML.
pub fn random(seed: u64) -> String {
    let mut rng = Rng::new(seed);
    let pick = |rng: &mut Rng, n: usize| ((rng.uniform(0.0, 1.0) * n as f64) as usize).min(n - 1);
    let n = 2 + pick(&mut rng, 19);
    let models = ["paper_vehicle", "double_integrator", "single_integrator"];
    let model = models[pick(&mut rng, models.len())];
    let nx = if model == "single_integrator" { 2 } else { 4 };
    let tp = 2 + pick(&mut rng, 9);
    let gamma = rng.uniform(0.0, 0.99);
    let steps = 150;
    // Starts on a grid (spacing 1) around (-6, -6); targets on a random
    // formation (spacing >= 1) around (6, 6).
    let cols = (n as f64).sqrt().ceil() as usize;
    let start = |i: usize| (-6.0 + (i % cols) as f64 * 1.2, -6.0 + (i / cols) as f64 * 1.2);
    let spread = rng.uniform(1.0, 1.6);
    let formation: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            let radius = if n == 1 {
                0.0
            } else {
                spread * n as f64 / std::f64::consts::TAU + 0.5
            };
            (radius * a.cos(), radius * a.sin())
        })
        .collect();
    let center = (6.0, 6.0);
    let mut s = String::new();
    let _ = writeln!(s, "# Generated by `dsmpc gen random --seed {seed}`.");
    let _ = writeln!(s, "name = \"random-{seed}\"\ndelta = 0.1\nsteps = {steps}\n");
    let _ = writeln!(s, "[controller]\ntp = {tp}\ngamma = {gamma:.4}\nlambda = 0.9\n");
    let (state_b, k) = if nx == 4 {
        (
            "[-12.0, -12.0, -2.0, -2.0]\nstate_max = [12.0, 12.0, 2.0, 2.0]",
            "[[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]]",
        )
    } else {
        ("[-12.0, -12.0]\nstate_max = [12.0, 12.0]", "[[1.0, 0.0], [0.0, 1.0]]")
    };
    let params = if model == "paper_vehicle" { "{ a = -3.0 }" } else { "{}" };
    let _ = writeln!(
        s,
        "[defaults]\nmodel = \"{model}\"\nparams = {params}\nstate_min = {state_b}\ninput_min = [-0.5, -0.5]\ninput_max = [0.5, 0.5]\nk = {k}\n"
    );
    let _ = writeln!(s, "[avoidance]\ndistance = 0.3\nphi = {:.3}\n", rng.uniform(0.05, 1.0));
    // Obstacles on the way: around the segment from the starts to the targets.
    let obstacles = pick(&mut rng, 9);
    let mut placed: Vec<(f64, f64, f64)> = Vec::new();
    let mut attempts = 0;
    while placed.len() < obstacles && attempts < 1000 {
        attempts += 1;
        let along = rng.uniform(0.25, 0.75);
        let (cx, cy) = (
            -6.0 + 12.0 * along + rng.uniform(-2.0, 2.0),
            -6.0 + 12.0 * along + rng.uniform(-2.0, 2.0),
        );
        let r = rng.uniform(0.2, 0.8);
        let clear_of = |(x, y): (f64, f64), margin: f64| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() > r + margin;
        let ok = placed.iter().all(|&(x, y, q)| clear_of((x, y), q + 0.6))
            && (0..n).all(|i| {
                clear_of(start(i), 0.6) && clear_of((center.0 + formation[i].0, center.1 + formation[i].1), 0.6)
            });
        if ok {
            placed.push((cx, cy, r));
        }
    }
    for (j, (cx, cy, r)) in placed.iter().enumerate() {
        let _ = writeln!(s, "[[obstacles]]\nname = \"o{j}\"\nbarrier = \"circle\"\nparams = {{ cx = {cx:.4}, cy = {cy:.4}, r = {r:.4} }}\n");
    }
    let zeros = if nx == 4 { ", 0.0, 0.0" } else { "" };
    for i in 0..n {
        let (x, y) = start(i);
        let _ = writeln!(
            s,
            "[[agents]]\nname = \"a{i}\"\nx0 = [{x:.4}, {y:.4}{zeros}]\nphi = {:.3}\n",
            rng.uniform(0.05, 1.0)
        );
    }
    let _ = writeln!(
        s,
        "[[leaders]]\nname = \"L\"\nstate = [{:.4}, {:.4}{zeros}]\n",
        center.0, center.1
    );
    let offset = |i: usize, j: Option<usize>| -> (f64, f64) {
        let (fx, fy) = formation[i];
        match j {
            None => (fx, fy),
            Some(j) => (fx - formation[j].0, fy - formation[j].1),
        }
    };
    let mut edges: Vec<(Option<usize>, usize)> = Vec::new();
    for i in 0..n {
        // A spanning structure from the leader: the first agent, and each
        // later one with some probability, hear the leader; the others an earlier agent.
        let first = if i == 0 || rng.uniform(0.0, 1.0) < 0.3 {
            None
        } else {
            Some(pick(&mut rng, i))
        };
        edges.push((first, i));
        for _ in 0..pick(&mut rng, 3) {
            let j = pick(&mut rng, n);
            if j != i && !edges.contains(&(Some(j), i)) {
                edges.push((Some(j), i));
            }
        }
    }
    for (from, to) in edges {
        let (dx, dy) = offset(to, from);
        let name = from.map_or("L".to_string(), |j| format!("a{j}"));
        let _ = writeln!(
            s,
            "[[edges]]\nfrom = \"{name}\"\nto = \"a{to}\"\noffset = [{dx:.4}, {dy:.4}{zeros}]\n"
        );
    }
    s
}
