//! `hil`: the bench's command line. Thin: the command tree and all work are in the `hil`
//! library ([`hil::cli`]).

fn main() -> std::process::ExitCode {
    hil::cli::main()
}
