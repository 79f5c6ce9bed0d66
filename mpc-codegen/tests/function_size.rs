//! The workspace's function-size rule (issue 12): no function of the compiler, the runtime, the
//! macros, the facade, the tests, examples or benches is longer than 150 lines, quote blocks
//! included.
//!
//! A function is counted from its `fn` line to the closing brace at the same indentation (as
//! rustfmt lays it out); declarations without a body are skipped. Run:
//! `cargo test -p mpc-codegen --test function_size -- --nocapture` (prints the largest five).

use std::fs;
use std::path::{Path, PathBuf};

/// The rule's limit, in lines.
const MAX_LINES: usize = 150;

/// The workspace's Rust sources (build output and version control skipped).
fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name();
        let name = name.to_string_lossy();
        if p.is_dir() {
            if name != "target" && !name.starts_with('.') {
                sources(&p, out);
            }
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

/// Whether `line` (without its indentation) starts a function item: qualifiers, then `fn name`.
fn is_fn_start(mut s: &str) -> bool {
    for q in [
        "pub(crate) ",
        "pub(super) ",
        "pub ",
        "const ",
        "async ",
        "unsafe ",
        "extern \"C\" ",
    ] {
        if let Some(rest) = s.strip_prefix(q) {
            s = rest;
        }
    }
    s.strip_prefix("fn ")
        .is_some_and(|r| r.starts_with(|c: char| c.is_alphabetic() || c == '_'))
}

/// (length, line) of every function with a body in `text`.
fn functions(text: &str) -> Vec<(usize, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let body = line.trim_start();
        if !is_fn_start(body) {
            continue;
        }
        let ind = line.len() - body.len();
        // A declaration without a body ends with `;` before any `{`.
        let mut j = i;
        let mut has_body = false;
        while j < lines.len() {
            let l = lines[j];
            if l.contains('{') {
                has_body = true;
                break;
            }
            if l.trim_end().ends_with(';') {
                break;
            }
            j += 1;
        }
        if !has_body {
            continue;
        }
        if lines[j].trim_end().ends_with('}') && j == i {
            out.push((1, i + 1));
            continue;
        }
        let close = (j..lines.len()).find(|&k| {
            let l = lines[k];
            l.len() > ind && l[..ind].trim().is_empty() && l[ind..].starts_with('}')
        });
        if let Some(k) = close {
            out.push((k - i + 1, i + 1));
        }
    }
    out
}

#[test]
fn no_function_is_longer_than_the_rule() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut files = Vec::new();
    sources(root, &mut files);
    assert!(files.len() > 100, "found only {} sources", files.len());
    let mut all = Vec::new();
    for f in &files {
        let text = fs::read_to_string(f).unwrap();
        for (len, line) in functions(&text) {
            let rel = f.strip_prefix(root).unwrap().display().to_string();
            all.push((len, rel, line));
        }
    }
    all.sort_by(|a, b| b.cmp(a));
    for (len, f, line) in all.iter().take(5) {
        eprintln!("{len} lines: {f}:{line}");
    }
    let over: Vec<_> = all.iter().filter(|(len, ..)| *len > MAX_LINES).collect();
    assert!(
        over.is_empty(),
        "functions over {MAX_LINES} lines: {over:?}"
    );
}

#[test]
fn the_counter_sees_a_long_function() {
    let mut text = String::from("/// doc\npub(crate) fn long(a: u8) -> u8 {\n");
    for _ in 0..200 {
        text.push_str("    let _ = a;\n");
    }
    text.push_str("    a\n}\n\nfn short() {}\n\ntrait T {\n    fn decl(&self);\n}\n");
    assert_eq!(functions(&text), vec![(203, 2), (1, 206)]);
}
