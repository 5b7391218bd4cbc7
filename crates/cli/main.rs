//! `gtubes`: the command line. Thin by design (ripgrep's two stages): `flags` parses with clap,
//! `request` turns the flags into the typed `gtubes_request::Request`, `cmd/*` calls the
//! library crates and prints.

mod cmd;
mod dist;
mod flags;
mod job;
mod progress;
mod request;
mod rusage;

use clap::{CommandFactory, FromArgMatches};

fn main() {
    // A negative number after a flag is its value (`--radius -1` then gets the value's own
    // message, not clap's "to pass '-1' as a value, use '-- -1'").
    let command = flags::Cli::command().mut_subcommands(|sc| {
        sc.mut_args(|a| {
            if a.get_action().takes_values() && !a.is_positional() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
    });
    let matches = command.get_matches();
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
        flags::Command::Build(mut a) => {
            a.explicit = explicit;
            cmd::build::run(&a)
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
        // Under MPI rank 0 alone prints, and has (every rank learnt of a failure on any).
        if !dist::quiet() && !e.is::<dist::Reported>() {
            eprintln!("gtubes: error: {e:#}");
        }
        std::process::exit(1);
    }
}
