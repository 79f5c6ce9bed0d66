//! `mpc-codegen`: inspect what the mpc macros generate.
//!
//! ```text
//! mpc-codegen expand FILE.rs                      the emitted code, pretty-printed
//! mpc-codegen report FILE.rs [--format md|latex|json]   the derivation
//! ```
//! Errors in FILE are reported as the compiler reports them, with line and column; exit status 1.

use mpc_codegen::emit::report::Format;
use mpc_codegen::inspect;
use std::process::ExitCode;

const USAGE: &str =
    "usage: mpc-codegen expand FILE.rs\n       mpc-codegen report FILE.rs [--format md|latex|json]";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(out) => {
            print!("{out}");
            ExitCode::SUCCESS
        }
        Err(msg) => {
            eprintln!("{msg}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &[String]) -> Result<String, String> {
    let (cmd, rest) = args.split_first().ok_or(USAGE)?;
    let mut file = None;
    let mut format = Format::Markdown;
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--format" => {
                let f = it.next().ok_or("--format needs md, latex or json")?;
                format = Format::from_name(f)
                    .ok_or_else(|| format!("unknown format `{f}`: accepted are md, latex, json"))?;
            }
            "-h" | "--help" => return Ok(format!("{USAGE}\n")),
            _ if file.is_none() => file = Some(a.clone()),
            _ => return Err(format!("unexpected argument `{a}`\n{USAGE}")),
        }
    }
    let path = file.ok_or(USAGE)?;
    let src = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    let macros = mpc_codegen::expand::MACROS;
    let result = match cmd.as_str() {
        "expand" => inspect::expand_source(&src, macros),
        "report" => inspect::report_source(&src, macros, format),
        _ => return Err(format!("unknown command `{cmd}`\n{USAGE}")),
    };
    result.map_err(|errs| {
        errs.iter()
            .map(|d| format!("{path}:{d}"))
            .collect::<Vec<_>>()
            .join("\n")
    })
}
