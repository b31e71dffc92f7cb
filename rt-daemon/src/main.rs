//! `rt-daemon`: the leg's real-time daemon. `simulate` runs a scripted scenario on the
//! in-process simulator and writes its trajectory as CSV.

use anyhow::Context;
use clap::{Parser, Subcommand};
use rt_daemon::scenario::Scenario;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(version, about = "The leg's 1 kHz real-time daemon")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scripted scenario on the simulator and write its trajectory (one row per 1 ms).
    Simulate {
        /// The scenario file (TOML; paths in it are relative to it).
        #[arg(long, short)]
        scenario: PathBuf,
        /// The CSV to write (the columns of the MuJoCo reference trajectories).
        #[arg(long, short)]
        out: PathBuf,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::Simulate { scenario, out } => {
            let s = Scenario::load(&scenario)?;
            s.run_to_file(&out)
                .with_context(|| format!("running {}", scenario.display()))?;
            eprintln!("wrote {} ({} rows)", out.display(), s.ticks + 1);
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rt-daemon: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
