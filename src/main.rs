//! `reorient`: the project's command-line tool. `main` only parses and dispatches.

mod cli;
mod command;

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = cli::Cli::parse();
    let result = match cli.command {
        cli::Command::Render(args) => command::render::run(&args),
        cli::Command::Scene(args) => command::scene::run(&args),
        cli::Command::Episode(args) => command::episode::run(&args),
        cli::Command::Datagen(args) => command::datagen::run(&args),
        cli::Command::Perceive(args) => command::perceive::run(&args),
        cli::Command::Eval(args) => command::eval::run(&args),
        cli::Command::Scenes(args) => command::scenes::run(&args),
        cli::Command::Launch(args) => command::launch::run(&args),
        cli::Command::Replay(args) => command::replay::run(&args),
        cli::Command::Play(args) => command::play::run(&args),
        cli::Command::Bench(args) => command::bench::run(&args),
        cli::Command::Profile(args) => command::profile::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
