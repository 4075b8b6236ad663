//! `reorient`: the project's command-line tool. Its one job is to parse the command line
//! ([`cli::Cli`], one [`cli::Command`] per subcommand with its argument struct) and dispatch to
//! the subcommand's module under [`command`], each with a `run(&args)`; the work itself lives
//! in the `shared/` libraries. An error is printed and the exit status is 1.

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
        cli::Command::Language(args) => command::language::run(&args),
        cli::Command::Eval(args) => command::eval::run(&args),
        cli::Command::Scenes(args) => command::scenes::run(&args),
        cli::Command::Launch(args) => command::launch::run(&args),
        cli::Command::Replay(args) => command::replay::run(&args),
        cli::Command::Play(args) => command::play::run(&args),
        cli::Command::Bench(args) => command::bench::run(&args),
        cli::Command::Profile(args) => command::profile::run(&args),
        cli::Command::Compare(args) => command::compare::run(&args),
        cli::Command::Certs(args) => command::certs::run(&args),
        cli::Command::Soak(args) => command::soak::run(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", describe(&err));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes, `: `-separated, leaving out a cause whose text the message so far
/// already holds (library errors often say their source themselves).
fn describe(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}
