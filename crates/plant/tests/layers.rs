//! The crate's layers: every `crate::` path in `src/` names a layer module
//! (`crate::error`, `crate::physics`, ...) the importing file may use. A file
//! may use its own layer and those below it; experiments and the RL task sit
//! side by side and do not use each other. So the module graph has no cycle,
//! and the root re-exports (`crate::Params`) stay for users only.

use std::path::{Path, PathBuf};

/// Layer modules from the bottom up, with their rank.
const LAYERS: [(&str, u32); 8] = [
    ("error", 0),
    ("physics", 1),
    ("reference", 2),
    ("control", 3),
    ("closed_loop", 4),
    ("experiments", 5),
    ("task", 5),
    ("policy", 6),
];

fn rank(layer: &str) -> Option<u32> {
    LAYERS.iter().find(|(name, _)| *name == layer).map(|&(_, rank)| rank)
}

fn source_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            source_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The layer a source file belongs to: its folder, or its file name at the top.
fn layer_of(relative: &Path) -> String {
    let first = relative.components().next().unwrap().as_os_str().to_string_lossy().into_owned();
    first.trim_end_matches(".rs").to_string()
}

/// The code of a line without its comment (string literals here hold no `//`
/// before a `crate::` path).
fn code(line: &str) -> &str {
    line.find("//").map_or(line, |at| &line[..at])
}

/// Every `crate::` edge of `text` as (line number, the module named after `crate::`).
fn edges(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let mut rest = code(line);
        while let Some(at) = rest.find("crate::") {
            let preceded_by_word = rest[..at].chars().last().is_some_and(|c| c.is_alphanumeric() || c == '_');
            rest = &rest[at + "crate::".len()..];
            if preceded_by_word {
                continue; // e.g. `fvvha_crate::`, not this crate
            }
            let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            out.push((number + 1, if name.is_empty() { rest.chars().take(1).collect() } else { name }));
        }
    }
    out
}

fn violations(src: &Path) -> Vec<String> {
    let mut files = Vec::new();
    source_files(src, &mut files);
    files.sort();
    let mut problems = Vec::new();
    for path in files {
        let relative = path.strip_prefix(src).unwrap();
        if relative == Path::new("lib.rs") {
            continue;
        }
        let from = layer_of(relative);
        let Some(from_rank) = rank(&from) else {
            problems.push(format!("{}: `{from}` is not in the layer table", relative.display()));
            continue;
        };
        let text = std::fs::read_to_string(&path).unwrap();
        for (line, to) in edges(&text) {
            let at = format!("{}:{line}", relative.display());
            match rank(&to) {
                None => problems
                    .push(format!("{at}: `crate::{to}` is not a layer module (import from the defining module)")),
                Some(to_rank) if to != from && to_rank >= from_rank => {
                    problems.push(format!("{at}: layer `{from}` uses `crate::{to}`, which is not below it"))
                }
                Some(_) => {}
            }
        }
    }
    problems
}

#[test]
fn every_crate_path_goes_down_the_layer_table() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let problems = violations(&src);
    assert!(problems.is_empty(), "layer violations:\n{}", problems.join("\n"));
}

#[test]
fn the_check_catches_an_upward_edge_a_sideways_edge_and_a_root_re_export() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("layers-{}", std::process::id()));
    let write = |file: &str, text: &str| {
        let path = dir.join(file);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    };
    write("physics/plant.rs", "use crate::control::Backstepping; // upward\n// crate::policy in a comment is fine\n");
    write("task/mod.rs", "use crate::experiments::cases::Case;\nuse crate::closed_loop::sim::ClosedLoop;\n");
    write("control/mod.rs", "fn f() -> crate::Result<()> { Ok(()) }\n");
    let problems = violations(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(problems.len(), 3, "{problems:#?}");
    assert!(problems[0].contains("control/mod.rs:1") && problems[0].contains("not a layer module"), "{}", problems[0]);
    assert!(problems[1].contains("physics/plant.rs:1") && problems[1].contains("crate::control"), "{}", problems[1]);
    assert!(problems[2].contains("task/mod.rs:1") && problems[2].contains("crate::experiments"), "{}", problems[2]);
}

/// The most lines of a Rust file in `crates/`: past it a file carries more
/// than one concern and is split (data tables would be exempt; there are none).
const MAX_FILE_LINES: usize = 600;

#[test]
fn no_rust_file_of_the_crates_passes_the_line_limit() {
    let crates = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut files = Vec::new();
    for krate in ["plant", "pyenv"] {
        for folder in ["src", "tests", "examples", "benches"] {
            let dir = crates.join(krate).join(folder);
            if dir.is_dir() {
                source_files(&dir, &mut files);
            }
        }
    }
    assert!(files.len() > 50, "found only {} files", files.len());
    let long: Vec<String> = files
        .iter()
        .filter_map(|path| {
            let lines = std::fs::read_to_string(path).unwrap().lines().count();
            (lines > MAX_FILE_LINES).then(|| format!("{}: {lines} lines", path.display()))
        })
        .collect();
    assert!(long.is_empty(), "over {MAX_FILE_LINES} lines:\n{}", long.join("\n"));
}
