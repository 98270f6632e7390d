//! The core reads bottom-up: every module imports only modules of a lower layer
//! (docs/architecture.md, "The layers of the core"). This test reads each file of
//! `src/` and checks every `crate::` path in its code (comments left out) against
//! the table below, the same order the architecture document states.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The layers, bottom first. A module may import modules of the layers before its own,
/// never one of its own layer or above. A module of `src/` missing here fails the test.
const LAYERS: &[(&str, &[&str])] = &[
    ("the CPU features the hot paths are cloned for", &["isa"]),
    (
        "leaves: limits, names, a run's log, orientation maps, loop stability, joint sines and cosines",
        &["limits", "names", "log", "rotation", "stability", "trig"],
    ),
    ("the error type and the failures it carries", &["error"]),
    ("the robot model", &["robot"]),
    ("dynamics (Model/Data, one algorithm a file)", &["dynamics"]),
    ("kinematics and external loads", &["kinematics", "load"]),
    ("IGM, joint trajectories and the reference trait, the analytic plant", &["igm", "trajectory", "plant"]),
    (
        "Cartesian and Fourier references, controllers, sensors, the MuJoCo plant",
        &["cartesian", "fourier", "control", "sensors", "mujoco"],
    ),
    ("the closed loop, and a run's defaults and named settings", &["sim", "defaults"]),
    ("many runs in lockstep under a policy", &["lockstep"]),
    ("the batch", &["batch"]),
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The module a file of `src/` belongs to: `src/x.rs` and `src/x/**` are `x`.
fn module_of(file: &Path) -> String {
    let rel = file.strip_prefix(src()).unwrap();
    let first = rel.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
    first.strip_suffix(".rs").map(str::to_owned).unwrap_or(first)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file with its comments (line, doc and block) and the insides of its
/// string and char literals blanked, so that only real paths remain; lines are kept.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    if b[i] == b'\n' {
                        out.push('\n');
                    }
                    i += 1;
                }
            }
        } else if c == b'"' {
            out.push('"');
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                if b.get(i) == Some(&b'\n') {
                    out.push('\n');
                }
                i += 1;
            }
            out.push('"');
            i += 1;
        } else if c == b'\'' && b.get(i + 2) == Some(&b'\'') {
            // 'x' (a lifetime such as 'a has no closing quote two bytes on).
            out.push_str("' '");
            i += 3;
        } else if c == b'\'' && b.get(i + 1) == Some(&b'\\') {
            out.push_str("' '");
            i += 2;
            while i < b.len() && b[i] != b'\'' {
                i += 1;
            }
            i += 1;
        } else {
            // Copy one whole character (the sources hold non-ASCII in comments and strings).
            let len = text[i..].chars().next().unwrap().len_utf8();
            out.push_str(&text[i..i + len]);
            i += len;
        }
    }
    out
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// Every (line, first path segment) named after `crate::`, a `crate::{a::X, b}` group
/// giving each of its members.
fn crate_paths(code: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    let mut from = 0;
    while let Some(p) = code[from..].find("crate::") {
        let at = from + p;
        from = at + "crate::".len();
        let before = code[..at].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // e.g. `lwrsim_crate::`, not this crate
        }
        let line = code[..at].matches('\n').count() + 1;
        let rest = code[from..].trim_start();
        if let Some(group) = rest.strip_prefix('{') {
            // The top-level members of the group.
            let (mut depth, mut start) = (0usize, 0usize);
            for (k, ch) in group.char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' if depth == 0 => {
                        found.push((line, ident_at(group[start..k].trim_start()).to_owned()));
                        break;
                    }
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        found.push((line, ident_at(group[start..k].trim_start()).to_owned()));
                        start = k + 1;
                    }
                    _ => {}
                }
            }
        } else {
            found.push((line, ident_at(rest).to_owned()));
        }
    }
    found.retain(|(_, name)| !name.is_empty());
    found
}

/// Every upward or unknown import of the crate's sources, as messages.
fn violations() -> Vec<String> {
    let layer: BTreeMap<&str, usize> =
        LAYERS.iter().enumerate().flat_map(|(k, (_, mods))| mods.iter().map(move |m| (*m, k))).collect();
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    files.sort();
    let mut bad = Vec::new();
    for file in files {
        let rel = file.strip_prefix(src().parent().unwrap()).unwrap().display().to_string();
        let module = module_of(&file);
        if module == "lib" {
            continue; // the root declares every module and re-exports the public names
        }
        let Some(&own) = layer.get(module.as_str()) else {
            bad.push(format!(
                "{rel}: module `{module}` is in no layer of tests/layers.rs (add it where its imports put it)"
            ));
            continue;
        };
        let code = code_only(&std::fs::read_to_string(&file).unwrap());
        for (line, name) in crate_paths(&code) {
            if name == module || name == "self" {
                continue;
            }
            match layer.get(name.as_str()) {
                None => bad.push(format!(
                    "{rel}:{line}: `crate::{name}` is not a module: import it from the module that defines it"
                )),
                Some(&k) if k >= own => bad.push(format!(
                    "{rel}:{line}: `{module}` (layer {own}: {}) imports `crate::{name}` (layer {k}: {}), {}",
                    LAYERS[own].0,
                    LAYERS[k].0,
                    if k == own { "a module of its own layer" } else { "a module above it" }
                )),
                Some(_) => {}
            }
        }
    }
    bad
}

#[test]
fn every_module_imports_only_modules_below_it() {
    let bad = violations();
    assert!(bad.is_empty(), "{} upward import(s) in the core:\n{}", bad.len(), bad.join("\n"));
}

#[test]
fn every_declared_module_exists_once() {
    let mut seen = Vec::new();
    for (_, mods) in LAYERS {
        for m in *mods {
            assert!(!seen.contains(m), "`{m}` is in two layers");
            seen.push(m);
            let (file, dir) = (src().join(format!("{m}.rs")), src().join(m).join("mod.rs"));
            assert!(file.exists() || dir.exists(), "layer table names `{m}`, but src/ has no {m}.rs or {m}/mod.rs");
        }
    }
}

#[test]
fn the_reader_finds_paths_in_code_and_not_in_comments_or_strings() {
    let code = code_only(
        "use crate::a::X; // crate::b\n/* crate::c */ let s = \"crate::d\";\nuse crate::{e::Y, f::{G, H}, g};\nx::<'a>(crate::h::z, 'c');",
    );
    let names: Vec<(usize, String)> = crate_paths(&code);
    let want: Vec<(usize, String)> =
        [(1, "a"), (3, "e"), (3, "f"), (3, "g"), (4, "h")].iter().map(|(l, n)| (*l, n.to_string())).collect();
    assert_eq!(names, want);
}
