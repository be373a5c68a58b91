//! `stereoservo`: the command line, in `cli/` (docs/cli.md).

mod cli;

fn main() {
    std::process::exit(cli::main());
}
