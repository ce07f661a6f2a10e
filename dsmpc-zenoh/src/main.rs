//! `dsmpc-agent`: DSMPC agents in separate processes over Zenoh.
//!
//! `dsmpc-agent agent` runs some agents of a scenario; `dsmpc-agent launch`
//! starts N such processes on loopback and writes the run's records;
//! `dsmpc-agent merge` puts together the parts of processes that ran on
//! other hosts. `dsmpc agent ...` and `dsmpc run ... --processes N` call it.

use clap::{Parser, Subcommand};
use dsmpc::cli::RunOptions;
use dsmpc_zenoh::{agent, launch};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dsmpc-agent",
    version,
    about = "DSMPC agents in separate processes over Zenoh"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs the named agents of a scenario and writes this process's part.
    Agent(agent::AgentArgs),
    /// Starts N agent processes on loopback and writes the run's records.
    Launch(launch::LaunchArgs),
    /// Puts the parts of a run's processes together into its records.
    Merge {
        #[command(flatten)]
        run: RunOptions,
        /// The processes' part.bin files.
        #[arg(long = "part", required = true)]
        parts: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Agent(args) => agent::run_agent(&args),
        Command::Launch(args) => launch::launch(&args),
        Command::Merge { run, parts, out } => launch::merge_files(&run, &parts, &out),
    };
    match result {
        Ok(summary) => {
            println!("{summary}");
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
