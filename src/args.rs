// The `dsmpc` command line's arguments, included by `main.rs` and by the
// test that every command line the docs show parses
// (`tests/documented_commands.rs`).

#[derive(Parser)]
#[command(
    name = "dsmpc",
    version,
    about = "Distributed safety-critical MPC for multi-agent formation control"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs one controller on a scenario and writes metrics.json, trajectory.csv, run.svg and replay.html.
    Run(RunArgs),
    /// Runs the grid of the paper's Table 1 and writes table.json and figures.
    Table(TableArgs),
    /// Validates a scenario file and prints what it describes.
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
    },
    /// Lists the built-in models with their barriers and relative degrees.
    Models,
    /// Writes a generated scenario.
    Gen {
        #[command(subcommand)]
        kind: GenKind,
    },
    /// Measures a DSMPC run: step, solve and round times, memory.
    Bench(BenchArgs),
    /// Runs some agents of a scenario as one process of a run over Zenoh
    /// (the `dsmpc-agent` program: `dsmpc agent --help` lists its options).
    #[command(disable_help_flag = true)]
    Agent {
        /// The options of `dsmpc-agent agent`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Runs DSMPC on every scenario of a directory (the zoo) and writes one table.
    Zoo {
        /// The directory of scenario files.
        #[arg(default_value = "scenarios/zoo")]
        dir: PathBuf,
        /// Output directory: zoo.json, zoo.md, index.html and each run's records.
        #[arg(long)]
        out: PathBuf,
        /// What to do when a subproblem fails.
        #[arg(long, value_enum, default_value = "fallback")]
        on_infeasible: InfeasiblePolicy,
        #[command(flatten)]
        solver: SolverArgs,
    },
}

#[derive(Subcommand)]
enum GenKind {
    /// A grid, ring or line formation following a leader through an obstacle field.
    Swarm {
        #[arg(long, default_value_t = 100)]
        agents: usize,
        #[arg(long, value_enum, default_value = "grid")]
        formation: Formation,
        #[arg(long, default_value_t = 10)]
        obstacles: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 5)]
        tp: usize,
        #[arg(long, default_value_t = 300)]
        steps: usize,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
    /// The zoo: every built-in model in a formation and a detour scenario.
    Zoo {
        /// Output directory (one file per scenario).
        #[arg(long)]
        out: PathBuf,
    },
    /// A formation task, the same for every model (3-8 robots in columns,
    /// 10-12 m to their places, 1-5 disks, starts up to 0.6 m/s, Tp 6-10):
    /// the arrival benchmark's.
    Task {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The model of every robot (any built-in model).
        #[arg(long)]
        model: String,
        /// Prediction horizon (default: drawn from the seed, 6-10).
        #[arg(long)]
        tp: Option<usize>,
        /// Every robot in a plant that is not its model, declared: gains
        /// and parameters 10 % off, a disturbance of 5 mm and 2 cm/s per
        /// step drawn this way, 1 cm of position noise.
        #[arg(long, value_enum)]
        world: Option<TaskWorld>,
        /// The plant's disturbance as a multiple of the one declared (with `--world`).
        #[arg(long, default_value_t = 1.0, requires = "world")]
        excess: f64,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
    /// A crossing: N agents, joined by no edge, each to its own place
    /// across a common region (a circle swap, or two groups crossing at
    /// right angles); only the encounter rule keeps them apart.
    Crossing {
        #[arg(long, default_value_t = 8)]
        agents: usize,
        /// The agents' models, taken in turn (repeat for a mixed team): any
        /// planar built-in model.
        #[arg(long = "model", required = true)]
        models: Vec<String>,
        #[arg(long, value_enum, default_value = "circle")]
        layout: CrossingLayout,
        /// Starts and places moved by up to 5 cm, headings turned by up to 0.05 rad.
        #[arg(long)]
        perturbed: bool,
        /// Turns the scene and draws the perturbations.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 8)]
        tp: usize,
        /// Steps (of 0.1 s).
        #[arg(long, default_value_t = 800)]
        steps: usize,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
    /// A random but valid scenario (2-20 agents, random graph, formation, obstacles, phi, Tp, gamma).
    Random {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The model of every agent (paper_vehicle, double_integrator,
        /// unicycle, bicycle, single_integrator); default: drawn from the seed among
        /// the battery's three.
        #[arg(long)]
        model: Option<String>,
        /// Agents start moving (speeds up to 2 towards their targets).
        #[arg(long)]
        moving: bool,
        /// The avoidance margin: plans keep this much more than the distance (m).
        #[arg(long, default_value_t = 0.0)]
        margin: f64,
        /// Encounter slots per agent (0: formation neighbours only keep
        /// their distance); default: `ENCOUNTER_SLOTS`.
        #[arg(long)]
        encounters: Option<usize>,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Scenario to measure; without it, a generated swarm of `--agents` agents.
    scenario: Option<PathBuf>,
    #[arg(long, default_value_t = 100)]
    agents: usize,
    /// Obstacles of the generated swarm (default: one per ten agents).
    #[arg(long)]
    obstacles: Option<usize>,
    /// Steps to run (default: the scenario's; 50 for a generated swarm).
    #[arg(long)]
    steps: Option<usize>,
    /// Prediction horizon (default: the scenario's; 5 for a generated swarm).
    #[arg(long)]
    tp: Option<usize>,
    #[command(flatten)]
    solver: SolverArgs,
    /// Also write the figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// How `dsmpc gen task --world` draws the disturbance.
#[derive(Clone, Copy, ValueEnum)]
enum TaskWorld {
    /// Zero-mean, uniform within the bound.
    Uniform,
    /// The bound at every step.
    Bias,
}

/// The layouts of `dsmpc gen crossing`.
#[derive(Clone, Copy, ValueEnum)]
enum CrossingLayout {
    /// On a circle, each agent to the point opposite its start.
    Circle,
    /// Two groups crossing at right angles.
    Groups,
}

impl CrossingLayout {
    fn runtime(self) -> dsmpc::crossing::Layout {
        match self {
            CrossingLayout::Circle => dsmpc::crossing::Layout::Circle,
            CrossingLayout::Groups => dsmpc::crossing::Layout::Groups,
        }
    }
}

/// The shapes of `dsmpc gen swarm`.
#[derive(Clone, Copy, ValueEnum)]
enum Formation {
    /// Rows of sqrt(N) agents along the way.
    Grid,
    /// A circle around the leader.
    Ring,
    /// A single file behind the leader.
    Line,
}

impl Formation {
    fn runtime(self) -> dsmpc::generate::Formation {
        match self {
            Formation::Grid => dsmpc::generate::Formation::Grid,
            Formation::Ring => dsmpc::generate::Formation::Ring,
            Formation::Line => dsmpc::generate::Formation::Line,
        }
    }
}

#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    run: RunOptions,
    /// dsmpc, mpc-dc, nc-dhcbf, clf-cbf, clf-cbf-relaxed or centralized.
    #[arg(long, value_parser = controller, default_value = "dsmpc")]
    controller: dsmpc::Method,
    /// Run DSMPC's agents in N processes that exchange over Zenoh on
    /// loopback (the `dsmpc-agent` program, `cargo build --release -p
    /// dsmpc-zenoh`); the records are those of the in-process run.
    #[arg(long)]
    processes: Option<usize>,
    /// With --processes: authenticate every link (one random password per
    /// process in OUT/credentials.txt).
    #[arg(long, requires = "processes", conflicts_with = "tls")]
    authenticate: bool,
    /// With --processes: mutual TLS on every link (one certificate per
    /// process from a CA made for the run, in OUT/tls/).
    #[arg(long, requires = "processes")]
    tls: bool,
    /// With --processes: rounds in real time, one per sampling period, as
    /// on robots.
    #[arg(long, requires = "processes")]
    pace: bool,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct TableArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}
