//! The `raytree` binary: parses the command line, runs the library, maps errors to exit codes.

use clap::Parser;

fn main() {
    let cli = raytree::cli::Cli::parse();
    if let Err(e) = raytree::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
