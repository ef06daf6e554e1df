//! The `r4` command line.

fn main() {
    eprintln!("r4: no subcommands are available yet");
    std::process::exit(2);
}
