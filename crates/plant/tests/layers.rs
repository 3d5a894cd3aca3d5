//! The crate's module graph. Every path of `src/` that starts at `crate::`,
//! `super::`, `self::` or a child module (also inside `use` groups) is
//! resolved to the file that defines the module it names, and two rules hold:
//!
//! - Layers: the first module of each resolved path is a layer module
//!   (`crate::error`, `crate::physics`, ...) the importing file may use. A
//!   file may use its own layer and those below it; experiments and the RL
//!   task sit side by side and do not use each other. The root re-exports
//!   (`crate::Params`) stay for users only.
//! - No cycle: no file uses, through any chain of files, a file that uses
//!   it, also within one layer. Declaring a module (`mod x;`) is no use, so a
//!   child may use its parent while the parent does not use it; a parent that
//!   re-exports its children keeps what they share in a file of its own.

use std::collections::{BTreeMap, BTreeSet};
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

/// The sources of `src` as (path relative to it with `/` separators, text).
fn read_sources(src: &Path) -> Vec<(String, String)> {
    let mut files = Vec::new();
    source_files(src, &mut files);
    files
        .iter()
        .map(|path| {
            let relative = path.strip_prefix(src).unwrap().components();
            let relative: Vec<_> = relative.map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
            (relative.join("/"), std::fs::read_to_string(path).unwrap())
        })
        .collect()
}

/// The module a file defines: `task/reward.rs` and `task/reward/mod.rs` are
/// `task::reward`, `lib.rs` the crate root.
fn module_of(file: &str) -> Vec<String> {
    let mut segments: Vec<String> = file.trim_end_matches(".rs").split('/').map(String::from).collect();
    if segments.last().is_some_and(|last| last == "mod" || last == "lib") {
        segments.pop();
    }
    segments
}

/// `text` with comments removed and the contents of string and character
/// literals blanked, line breaks kept: what is left is code, whose braces
/// and paths are the module structure.
fn code(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let at = |index: usize| chars.get(index).copied();
    let mut out = String::with_capacity(text.len());
    let blank = |out: &mut String, c: char| out.push(if c == '\n' { '\n' } else { ' ' });
    let mut i = 0;
    while i < chars.len() {
        let (c, next) = (chars[i], at(i + 1));
        let word_at = |back: usize| i >= back && (chars[i - back].is_alphanumeric() || chars[i - back] == '_');
        // `r` starts a raw string alone or after a lone `b` (`br".."`), not inside a word.
        let raw = c == 'r' && matches!(next, Some('"' | '#')) && (!word_at(1) || (chars[i - 1] == 'b' && !word_at(2)));
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            loop {
                if chars[i] == '/' && at(i + 1) == Some('*') {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && at(i + 1) == Some('/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, chars[i]);
                    i += 1;
                }
            }
        } else if c == '"' || raw {
            // A string, raw (r"..", r#".."#) or not; a `b` before it stays as code.
            let hashes = if raw { chars[i + 1..].iter().take_while(|&&c| c == '#').count() } else { 0 };
            if raw && at(i + 1 + hashes) != Some('"') {
                out.push(c); // `r#ident`, not a string
                i += 1;
                continue;
            }
            i += if raw { 2 + hashes } else { 1 };
            out.push_str("\"\"");
            loop {
                if !raw && chars[i] == '\\' {
                    blank(&mut out, chars[i + 1]);
                    i += 2;
                } else if chars[i] == '"' && chars[i + 1..].iter().take(hashes).all(|&c| c == '#') {
                    i += 1 + hashes;
                    break;
                } else {
                    blank(&mut out, chars[i]);
                    i += 1;
                }
            }
        } else if c == '\'' && (next == Some('\\') || at(i + 2) == Some('\'')) {
            // A character literal ('x', '\n', '\u{7f}'); otherwise a lifetime.
            i += 1;
            while chars[i] != '\'' {
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Word(String),
    Path, // `::`
    Open,
    Close,
    Glob,
    Other(char),
}

/// The tokens of `code` with their line numbers.
fn tokens(code: &str) -> Vec<(usize, Token)> {
    let mut out = Vec::new();
    for (number, line) in code.lines().enumerate() {
        let mut chars = line.chars().peekable();
        while let Some(c) = chars.next() {
            let token = match c {
                c if c.is_alphanumeric() || c == '_' => {
                    let mut word = c.to_string();
                    while let Some(&c) = chars.peek().filter(|c| c.is_alphanumeric() || **c == '_') {
                        word.push(c);
                        chars.next();
                    }
                    Token::Word(word)
                }
                ':' if chars.peek() == Some(&':') => {
                    chars.next();
                    Token::Path
                }
                '{' => Token::Open,
                '}' => Token::Close,
                '*' => Token::Glob,
                c if c.is_whitespace() => continue,
                c => Token::Other(c),
            };
            out.push((number + 1, token));
        }
    }
    out
}

/// The paths of a path or `use` tree starting at `tokens[*at]` (a word after
/// which `::` follows), each as its segments after `prefix`: `a::{b, c::{self,
/// d}}` gives `a::b`, `a::c` and `a::c::d`. A glob names the module it is in.
fn path_tree(tokens: &[(usize, Token)], at: &mut usize, mut prefix: Vec<String>) -> Vec<Vec<String>> {
    loop {
        match tokens.get(*at).map(|(_, t)| t) {
            Some(Token::Word(word)) => {
                // `self` after a prefix names the prefix itself (`a::{self, b}`).
                if word != "self" || prefix.is_empty() {
                    prefix.push(word.clone());
                }
                *at += 1;
            }
            Some(Token::Glob) => {
                *at += 1;
                return vec![prefix];
            }
            Some(Token::Open) => {
                *at += 1;
                let mut paths = Vec::new();
                while let Some((_, token)) = tokens.get(*at) {
                    let before = *at;
                    match token {
                        Token::Close => break,
                        Token::Word(word) if word == "as" => *at += 2,
                        Token::Word(_) | Token::Open | Token::Glob => {
                            paths.extend(path_tree(tokens, at, prefix.clone()))
                        }
                        _ => {}
                    }
                    if *at == before {
                        *at += 1; // a comma
                    }
                }
                *at += 1;
                return paths;
            }
            _ => return vec![prefix],
        }
        if tokens.get(*at).map(|(_, t)| t) != Some(&Token::Path) {
            return vec![prefix];
        }
        *at += 1;
    }
}

/// One use of a module by a file: the line and the absolute path named.
struct Edge {
    line: usize,
    path: Vec<String>,
}

/// Every module path that `text`, the file of module `module`, names; the
/// modules of the crate are `modules`.
fn edges(text: &str, module: &[String], modules: &BTreeSet<Vec<String>>) -> Vec<Edge> {
    let tokens = tokens(&code(text));
    let mut out = Vec::new();
    // The inline modules (`mod tests { .. }`) around the current token, with
    // the brace depth they opened at.
    let mut inline: Vec<(usize, String)> = Vec::new();
    let mut inline_modules: BTreeSet<Vec<String>> = BTreeSet::new();
    let mut depth = 0;
    let mut at = 0;
    while at < tokens.len() {
        let here: Vec<String> = module.iter().cloned().chain(inline.iter().map(|(_, name)| name.clone())).collect();
        let token = |k: usize| tokens.get(at + k).map(|(_, t)| t);
        match &tokens[at].1 {
            Token::Open => depth += 1,
            Token::Close => {
                depth -= 1;
                if inline.last().is_some_and(|&(opened, _)| opened == depth) {
                    inline.pop();
                }
            }
            Token::Word(word) if word == "mod" => {
                if let (Some(Token::Word(name)), Some(Token::Open)) = (token(1), token(2)) {
                    inline.push((depth, name.clone()));
                    inline_modules.insert([here.clone(), vec![name.clone()]].concat());
                    depth += 1;
                    at += 3;
                    continue;
                }
            }
            Token::Word(word)
                if token(1) == Some(&Token::Path)
                    && !(at > 0 && matches!(tokens[at - 1].1, Token::Path | Token::Other('$' | '.'))) =>
            {
                let child = [here.clone(), vec![word.clone()]].concat();
                let base = match word.as_str() {
                    "crate" => Some(Vec::new()),
                    "super" | "self" => Some(here.clone()),
                    _ if modules.contains(&child) || inline_modules.contains(&child) => Some(here.clone()),
                    _ => None, // another crate, a type, an enum variant
                };
                let line = tokens[at].0;
                let paths = path_tree(&tokens, &mut at, Vec::new());
                if let Some(base) = base {
                    for path in paths {
                        let mut absolute = base.clone();
                        let mut segments = path.into_iter().skip_while(|s| s == "crate").peekable();
                        while let Some(segment) = segments.next_if(|s| s == "super" || s == "self") {
                            if segment == "super" {
                                absolute.pop();
                            }
                        }
                        absolute.extend(segments);
                        out.push(Edge { line, path: absolute });
                    }
                }
                continue;
            }
            _ => {}
        }
        at += 1;
    }
    out
}

/// The file of the deepest module that `path` starts with.
fn defining_file<'a>(path: &[String], files: &'a BTreeMap<Vec<String>, String>) -> &'a str {
    (0..=path.len()).rev().find_map(|len| files.get(&path[..len])).expect("the crate root is a file")
}

/// The layer and cycle violations of the crate whose `src/` holds `sources`
/// (relative path, text).
fn violations(sources: &[(String, String)]) -> Vec<String> {
    let files: BTreeMap<Vec<String>, String> =
        sources.iter().map(|(file, _)| (module_of(file), file.clone())).collect();
    let modules: BTreeSet<Vec<String>> = files.keys().cloned().collect();
    let mut problems = Vec::new();
    // file -> the files it uses, each with the first line that does.
    let mut graph: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
    let mut sorted: Vec<&(String, String)> = sources.iter().collect();
    sorted.sort();
    for (file, text) in sorted {
        let uses = graph.entry(file.as_str()).or_default();
        let module = module_of(file);
        let from = module.first().map(String::as_str);
        let from_rank = from.map(|from| (from, rank(from)));
        if let Some((from, None)) = from_rank {
            problems.push(format!("{file}: `{from}` is not in the layer table"));
            continue;
        }
        for Edge { line, path } in edges(text, &module, &modules) {
            let target = defining_file(&path, &files);
            // A use of the root (`crate::Params`) is a layer violation, reported as one below.
            if target != file && !module_of(target).is_empty() {
                uses.entry(target).or_insert(line);
            }
            let Some((from, Some(from_rank))) = from_rank else { continue }; // the root re-exports
            let to = path.first().map_or("", String::as_str);
            let at = format!("{file}:{line}");
            match rank(to) {
                None => problems
                    .push(format!("{at}: `crate::{to}` is not a layer module (import from the defining module)")),
                Some(to_rank) if to != from && to_rank >= from_rank => {
                    problems.push(format!("{at}: layer `{from}` uses `crate::{to}`, which is not below it"))
                }
                Some(_) => {}
            }
        }
    }
    problems.extend(cycles(&graph).iter().map(|cycle| format!("module cycle: {cycle}")));
    problems
}

/// The files that `from` uses, directly or through others, and itself.
fn reachable<'a>(graph: &BTreeMap<&'a str, BTreeMap<&'a str, usize>>, from: &'a str) -> BTreeSet<&'a str> {
    let mut seen = BTreeSet::from([from]);
    let mut stack = vec![from];
    while let Some(file) = stack.pop() {
        for &next in graph.get(file).into_iter().flat_map(|uses| uses.keys()) {
            if seen.insert(next) {
                stack.push(next);
            }
        }
    }
    seen
}

/// One cycle of each strongly connected group of files of `graph`, as
/// `a.rs:line -> b.rs:line -> a.rs` (each line the first use of the next
/// file), followed by the group's other files.
fn cycles(graph: &BTreeMap<&str, BTreeMap<&str, usize>>) -> Vec<String> {
    let reach: BTreeMap<&str, BTreeSet<&str>> = graph.keys().map(|&file| (file, reachable(graph, file))).collect();
    let mut reported: BTreeSet<&str> = BTreeSet::new();
    let mut out = Vec::new();
    for &start in graph.keys() {
        let group: BTreeSet<&str> =
            reach[start].iter().copied().filter(|&other| other != start && reach[other].contains(start)).collect();
        if group.is_empty() || reported.contains(start) {
            continue;
        }
        reported.extend(&group);
        reported.insert(start);
        // The shortest way back to `start`, breadth first.
        let mut previous: BTreeMap<&str, &str> = BTreeMap::new();
        let mut queue = std::collections::VecDeque::from([start]);
        'search: while let Some(file) = queue.pop_front() {
            for &next in graph[file].keys() {
                if next == start {
                    previous.insert(start, file);
                    break 'search;
                }
                if group.contains(next) && !previous.contains_key(next) {
                    previous.insert(next, file);
                    queue.push_back(next);
                }
            }
        }
        let mut chain = vec![start];
        while chain.len() == 1 || chain.last() != Some(&start) {
            chain.push(previous[chain.last().unwrap()]);
        }
        chain.reverse();
        let steps: Vec<String> = chain.windows(2).map(|w| format!("{}:{}", w[0], graph[w[0]][w[1]])).collect();
        let others: Vec<&str> = group.iter().copied().filter(|file| !chain.contains(file)).collect();
        let also = if others.is_empty() {
            String::new()
        } else {
            format!(" (also mutually dependent: {})", others.join(", "))
        };
        out.push(format!("{} -> {start}{also}", steps.join(" -> ")));
    }
    out
}

#[test]
fn every_path_goes_down_the_layer_table_and_no_module_uses_itself_through_others() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let sources = read_sources(&src);
    assert!(sources.len() > 50, "found only {} files", sources.len());
    let problems = violations(&sources);
    assert!(problems.is_empty(), "module graph violations:\n{}", problems.join("\n"));
}

#[test]
fn the_check_catches_wrong_layers_and_cycles_through_every_kind_of_path() {
    let sources: Vec<(String, String)> = [
        ("lib.rs", "pub mod control;\npub use control::Controller;\n"),
        ("physics/mod.rs", "pub mod lanes;\npub mod math;\n"),
        (
            "physics/plant.rs",
            "use crate::control::Backstepping; // upward\n// crate::policy in a comment is fine\n\
             const TEXT: &str = \"use crate::policy::Policy; {\";\nconst BRACE: char = '{';\n\
             const RAW: &str = r#\"crate::policy {\"#; /* crate::policy { */\n",
        ),
        // Sibling files that use each other, through nested groups.
        ("physics/lanes.rs", "use super::{math::{self, exp}, params::Params};\n"),
        ("physics/math.rs", "pub fn exp<'a>(x: &'a f64) -> f64 {\n    crate::physics::lanes::Lane::exp(*x)\n}\n"),
        ("physics/params.rs", "pub struct Params;\n"),
        ("task/mod.rs", "use crate::experiments::cases::Case;\nuse crate::closed_loop::sim::ClosedLoop;\n"),
        // A child uses its parent, which uses the child by a bare path; the
        // inline test module's `super` is the child's own file.
        ("control/mod.rs", "mod pid;\npub trait Controller {}\nfn f() -> crate::Result<()> { pid::run() }\n"),
        ("control/pid.rs", "use super::Controller;\n#[cfg(test)]\nmod tests {\n    use super::*;\n}\n"),
        // A parent names its child by `self::`, the child its parent by `super::super`.
        ("reference/mod.rs", "pub use self::paper::Spec;\npub const CYCLE_DEG: f64 = 720.0;\n"),
        ("reference/paper.rs", "use super::super::reference::CYCLE_DEG;\n"),
        // A child used by its parent that does not use the parent: no cycle.
        ("experiments/mod.rs", "pub mod cases;\npub use cases::Case;\n"),
        ("experiments/cases.rs", "pub struct Case;\nmod tests {\n    use super::*;\n}\n"),
    ]
    .iter()
    .map(|&(file, text)| (file.to_string(), text.to_string()))
    .collect();
    let problems = violations(&sources);
    let expected = [
        "control/mod.rs:3: `crate::Result` is not a layer module (import from the defining module)",
        "physics/plant.rs:1: layer `physics` uses `crate::control`, which is not below it",
        "task/mod.rs:1: layer `task` uses `crate::experiments`, which is not below it",
        "module cycle: control/mod.rs:3 -> control/pid.rs:1 -> control/mod.rs",
        "module cycle: physics/lanes.rs:1 -> physics/math.rs:2 -> physics/lanes.rs",
        "module cycle: reference/mod.rs:1 -> reference/paper.rs:1 -> reference/mod.rs",
    ];
    assert_eq!(problems, expected, "{problems:#?}");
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
