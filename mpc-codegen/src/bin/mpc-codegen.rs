//! `mpc-codegen`: inspect what the mpc macros generate.
//!
//! ```text
//! mpc-codegen expand FILE.rs [--full] [--item NAME]                    the emitted code, pretty-printed
//! mpc-codegen report FILE.rs [--format md|latex|json] [--item NAME]     the derivation
//! mpc-codegen header FILE.rs [-o OUT.h] [--item NAME]                   the C header of `c_api`
//! ```
//! `--item NAME` restricts the output to the annotated struct `NAME`; `expand` prints tables of
//! more than 16 numbers as `[/* N numbers (--full prints them) */]` unless `--full`.
//! Errors in FILE are reported as the compiler reports them, with line and column; exit status 1.

use mpc_codegen::emit::report::Format;
use mpc_codegen::inspect;
use std::process::ExitCode;

const USAGE: &str = "usage: mpc-codegen expand FILE.rs [--full] [--item NAME]\n       mpc-codegen report FILE.rs [--format md|latex|json] [--item NAME]\n       mpc-codegen header FILE.rs [-o OUT.h] [--item NAME]";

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
    let mut only = None;
    let mut output = None;
    let mut full = false;
    let mut it = rest.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--format" => {
                let f = it.next().ok_or("--format needs md, latex or json")?;
                format = Format::from_name(f)
                    .ok_or_else(|| format!("unknown format `{f}`: accepted are md, latex, json"))?;
            }
            "--full" => full = true,
            "-o" => output = Some(it.next().ok_or("-o needs a file name")?.clone()),
            "--item" => only = Some(it.next().ok_or("--item needs a struct name")?.clone()),
            "-h" | "--help" => return Ok(format!("{USAGE}\n")),
            _ if file.is_none() => file = Some(a.clone()),
            _ => return Err(format!("unexpected argument `{a}`\n{USAGE}")),
        }
    }
    let path = file.ok_or(USAGE)?;
    let src = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    let macros = mpc_codegen::expand::MACROS;
    let result = match cmd.as_str() {
        "expand" => {
            let elide = (!full).then_some(inspect::ELIDE_ABOVE);
            inspect::expand_source_with(&src, macros, only.as_deref(), elide)
        }
        "report" => inspect::report_source(&src, macros, format, only.as_deref()),
        "header" => {
            let stem = output
                .as_deref()
                .and_then(|o| std::path::Path::new(o).file_stem()?.to_str())
                .unwrap_or("mpc_controller");
            let guard = mpc_codegen::header::include_guard(stem);
            mpc_codegen::header::header_source(&src, macros, only.as_deref(), &guard)
        }
        _ => return Err(format!("unknown command `{cmd}`\n{USAGE}")),
    };
    let text = result.map_err(|errs| {
        errs.iter()
            .map(|d| format!("{path}:{d}"))
            .collect::<Vec<_>>()
            .join("\n")
    })?;
    match output {
        Some(o) => {
            std::fs::write(&o, text).map_err(|e| format!("{o}: {e}"))?;
            Ok(String::new())
        }
        None => Ok(text),
    }
}
