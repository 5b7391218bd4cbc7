//! `gtubes`: the command line. Thin by design (ripgrep's two stages): `flags` parses with clap,
//! `job` turns flags into validated library inputs, `cmd/*` calls the library crates.

mod camera;
mod cmd;
mod flags;
mod job;
mod progress;
mod rusage;
mod scenefile;
mod style;

use clap::{CommandFactory, FromArgMatches};

fn main() {
    let matches = flags::Cli::command().get_matches();
    let cli = flags::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    // Which flags were typed, so a scene file fills in only the others.
    let explicit = flags::Explicit::from_matches(matches.subcommand().map(|(_, m)| m));
    let result = match cli.command {
        flags::Command::Render(mut a) => {
            a.explicit = explicit;
            cmd::render::run(&a)
        }
        flags::Command::Info(mut a) => {
            a.explicit = explicit;
            cmd::info::run(&a)
        }
        flags::Command::View(mut a) => {
            a.explicit = explicit;
            cmd::view::run(&a)
        }
        flags::Command::Bench(mut a) => {
            a.explicit = explicit;
            cmd::bench::run(&a)
        }
        flags::Command::Convert(mut a) => {
            a.explicit = explicit;
            cmd::convert::run(&a)
        }
        flags::Command::Tessellate(mut a) => {
            a.explicit = explicit;
            cmd::tessellate::run(&a)
        }
        flags::Command::Generate(a) => cmd::generate::generate(&a),
        flags::Command::Assemble(a) => cmd::generate::assemble(&a),
    };
    if let Err(e) = result {
        eprintln!("gtubes: error: {e:#}");
        std::process::exit(1);
    }
}
