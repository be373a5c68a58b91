//! `stereoservo`: see `cli.rs` and README.md.

mod cli;

fn main() {
    std::process::exit(cli::main());
}
