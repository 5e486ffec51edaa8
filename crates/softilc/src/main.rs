//! `softilc`: the command line of the softilc project.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "softilc",
    version,
    about = "Model, simulate and learn to control tendon-driven continuum soft robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate the model of a robot at one state: M, C, G, K, D, A, tip pose and Jacobian, energies.
    Model {
        /// Robot file (RON), e.g. scenarios/robots/two-pcc-upright.ron.
        #[arg(long)]
        robot: PathBuf,
        /// Configuration q, comma separated (rad, m).
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            required = true
        )]
        q: Vec<f64>,
        /// Velocity q̇, comma separated (default zero).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        qdot: Option<Vec<f64>>,
        /// Actuator inputs u (N or N·m), comma separated; adds q̈ to the output.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        u: Option<Vec<f64>>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Run a scenario (RON) on its simulated twin: learning runs, PD baseline, results in --out.
    Run {
        /// Scenario file, e.g. scenarios/disturbance.ron.
        scenario: PathBuf,
        /// Output folder (summary.json, traces/).
        #[arg(long)]
        out: PathBuf,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Model {
            robot,
            q,
            qdot,
            u,
            json,
        } => {
            let robot = softilc::load_robot(&robot)?;
            let report = softilc::evaluate(&robot, &q, qdot.as_deref(), u.as_deref())
                .with_context(|| format!("evaluating robot {}", robot.name))?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&report).context("serialising the report")?
                );
            } else {
                print!("{}", report.to_text());
            }
        }
        Command::Run {
            scenario,
            out,
            quiet,
        } => {
            let scenario = softilc::load_scenario(&scenario)?;
            let options = softilc::RunOptions {
                out: out.clone(),
                quiet,
            };
            if !scenario.spec.speed_series.is_empty() {
                let series = softilc::run_speed_series(&scenario, &options)?;
                if !quiet {
                    for p in &series.speed_series {
                        eprintln!(
                            "{}: t_f = {} s: {} after {} iterations (RMS {:.5}, PD {:.5})",
                            series.scenario,
                            p.duration,
                            if p.converged {
                                "converged"
                            } else {
                                "not converged"
                            },
                            p.iterations,
                            p.rms_final.unwrap_or(f64::NAN),
                            p.pd_rms.unwrap_or(f64::NAN)
                        );
                        if let Some(e) = &p.error {
                            eprintln!("{}: t_f = {} s: {e}", series.scenario, p.duration);
                        }
                    }
                }
                return Ok(());
            }
            let summary = softilc::run_scenario(&scenario, &options)?;
            if !quiet {
                let last = summary.per_iteration.last().map_or(f64::NAN, |r| r.rms);
                eprintln!(
                    "{}: {} after {} iterations (RMS {:.5}); results in {}",
                    summary.scenario,
                    if summary.converged {
                        "converged"
                    } else {
                        "not converged"
                    },
                    summary.iterations,
                    last,
                    out.display()
                );
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
