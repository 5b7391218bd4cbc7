//! `gtubes`: the command line. Thin by design (ripgrep's two stages): `flags` parses with clap,
//! `job` turns flags into validated library inputs, `cmd/*` calls the library crates.

mod cmd;
mod flags;
mod job;
mod progress;
mod rusage;
mod style;

use clap::Parser;

fn main() {
    let cli = flags::Cli::parse();
    let result = match cli.command {
        flags::Command::Render(a) => cmd::render::run(&a),
        flags::Command::Info(a) => cmd::info::run(&a),
        flags::Command::View(a) => cmd::view::run(&a),
        flags::Command::Bench(a) => cmd::bench::run(&a),
        flags::Command::Convert(a) => cmd::convert::run(&a),
        flags::Command::Generate(a) => cmd::generate::generate(&a),
        flags::Command::Assemble(a) => cmd::generate::assemble(&a),
    };
    if let Err(e) = result {
        eprintln!("gtubes: error: {e:#}");
        std::process::exit(1);
    }
}
