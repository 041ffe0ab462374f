//! `docs/architecture.md` tells the truth: its "Rooms" table's "depends on" column is the
//! dependency graph of the code.
//!
//! The rules, by string scanning (no parser, so they stay simple):
//!
//! - A room is a module declared `pub mod NAME;` in `src/lib.rs` (its files are
//!   `src/NAME.rs` and everything under `src/NAME/`), or `main.rs`. Every room has a row
//!   and every row is a room; a row's name is read without backticks and a trailing `/`.
//! - The column is a comma-separated list; each item's first word (up to a space or `(`,
//!   the rest being a comment, e.g. `homography (points)`), cut at `::`
//!   (`features::front_end` is `features`), names another room or a crate of
//!   `[dependencies]` in `Cargo.toml` (`-` and `_` alike). `—` is an empty list. Anything
//!   else is a typo and fails.
//! - What the code uses: a path `crate::ROOM…` (`homography_servo::ROOM…` in `main.rs`),
//!   including each member of a group `crate::{ROOM_A, ROOM_B::x}`, names ROOM; `crate::na`
//!   is the `nalgebra` crate (re-exported through `k`). A path starting with a dependency's
//!   name (`wgpu::…`, `image::…`) names that crate. Only paths that do not follow another
//!   `::` count, so `std::image::x` is not `image`. `//` comments (doc links included) are
//!   not code; unit tests are not the room's dependencies: files named `tests.rs`, and a
//!   file from a `#[cfg(test)]` line followed by `mod NAME {` to its end, are skipped.
//! - The test fails, naming the room, the item and a file, when the code uses a room or a
//!   crate the row does not list, or the row lists one the code no longer uses. The crates
//!   every room may use without saying so are [`EVERYWHERE`]; listed, they must be used.
//! - `super::` paths do not leave a room, except from its root file (`src/NAME.rs`,
//!   `src/NAME/mod.rs`): there `super::OTHER_ROOM` fails too (write `crate::OTHER_ROOM`).

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Crates any room uses without the map listing them: the linear algebra, serde derives and
/// JSON, error types, logs, seeded randomness.
const EVERYWHERE: &[&str] = &[
    "nalgebra",
    "serde",
    "serde_json",
    "thiserror",
    "tracing",
    "rand",
    "rand_chacha",
    "rand_distr",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The rooms of `src/lib.rs`, and `main.rs`.
fn rooms() -> BTreeSet<String> {
    let lib = fs::read_to_string(root().join("src/lib.rs")).unwrap();
    let mut rooms: BTreeSet<String> = lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';').trim().to_string())
        .collect();
    rooms.insert("main.rs".into());
    rooms
}

/// The `[dependencies]` of `Cargo.toml`, `-` written `_`.
fn dependencies() -> BTreeSet<String> {
    let toml = fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let mut section = "";
    let mut deps = BTreeSet::new();
    for line in toml.lines().map(str::trim) {
        if line.starts_with('[') {
            section = line;
        } else if section == "[dependencies]" && !line.starts_with('#') {
            if let Some((name, _)) = line.split_once('=') {
                deps.insert(name.trim().replace('-', "_"));
            }
        }
    }
    deps
}

/// The "Rooms" table: room → listed items, `-` written `_`.
fn map() -> BTreeMap<String, BTreeSet<String>> {
    let doc = fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let table = doc
        .split("## Rooms")
        .nth(1)
        .expect("docs/architecture.md has a `## Rooms` section");
    let mut map = BTreeMap::new();
    for line in table.lines().skip_while(|l| !l.starts_with('|')) {
        if !line.starts_with('|') {
            break;
        }
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let (name, depends) = (cells[1], cells[cells.len() - 2]);
        if name == "module" || name.starts_with("---") {
            continue;
        }
        let name = name.trim_matches('`').trim_end_matches('/').to_string();
        let items = depends
            .split(',')
            .map(|item| {
                let word = item
                    .trim()
                    .split([' ', '('])
                    .next()
                    .unwrap_or("")
                    .trim_matches('`');
                word.split("::").next().unwrap_or("").replace('-', "_")
            })
            .filter(|w| !w.is_empty() && w != "—")
            .collect();
        map.insert(name, items);
    }
    map
}

/// The code of a file that counts: `//` comments and the unit-test module cut.
fn code_of(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let mut code = String::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim() == "#[cfg(test)]" {
            let next = lines.get(i + 1).map_or("", |l| l.trim());
            if next.starts_with("mod ") && next.ends_with('{') {
                break;
            }
        }
        code.push_str(line.split("//").next().unwrap_or(""));
        code.push('\n');
    }
    code
}

/// Every path start `A::B` in `code` (not after another `::`): (A, the members B, one or
/// several for a `{…}` group).
fn path_starts(code: &str) -> Vec<(String, Vec<String>)> {
    let chars: Vec<char> = code.chars().collect();
    let mut starts = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        if !ident_char(chars[i]) || (i > 0 && (ident_char(chars[i - 1]) || chars[i - 1] == ':')) {
            i += 1;
            continue;
        }
        let begin = i;
        while i < chars.len() && ident_char(chars[i]) {
            i += 1;
        }
        let first: String = chars[begin..i].iter().collect();
        if chars.get(i) != Some(&':') || chars.get(i + 1) != Some(&':') {
            continue;
        }
        let mut j = i + 2;
        let members = if chars.get(j) == Some(&'{') {
            // Members at depth 1: the first word after `{` and after each `,`.
            let mut depth = 0;
            let mut members = Vec::new();
            let mut expect = true;
            while j < chars.len() {
                let c = chars[j];
                match c {
                    '{' => {
                        depth += 1;
                        expect = depth == 1;
                    }
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    ',' if depth == 1 => expect = true,
                    c if ident_char(c) && expect && depth == 1 => {
                        let b = j;
                        while j < chars.len() && ident_char(chars[j]) {
                            j += 1;
                        }
                        members.push(chars[b..j].iter().collect());
                        expect = false;
                        continue;
                    }
                    c if !c.is_whitespace() => expect = false,
                    _ => {}
                }
                j += 1;
            }
            members
        } else {
            let b = j;
            while j < chars.len() && ident_char(chars[j]) {
                j += 1;
            }
            vec![chars[b..j].iter().collect()]
        };
        starts.push((first, members));
        i = j;
    }
    starts
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// What the code uses: room → item → the first file using it.
fn code_uses(
    rooms: &BTreeSet<String>,
    deps: &BTreeSet<String>,
) -> (BTreeMap<String, BTreeMap<String, String>>, Vec<String>) {
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut uses: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut escapes = Vec::new();
    for file in files {
        let rel = file.strip_prefix(&src).unwrap();
        let parts: Vec<String> = rel
            .iter()
            .map(|p| p.to_string_lossy().into_owned())
            .collect();
        if parts == ["lib.rs"] || parts.last().is_some_and(|p| p == "tests.rs") {
            continue;
        }
        let room = if parts == ["main.rs"] {
            "main.rs".to_string()
        } else {
            parts[0].trim_end_matches(".rs").to_string()
        };
        let is_root_file = parts.len() == 1 || (parts.len() == 2 && parts[1] == "mod.rs");
        let own_prefix = if room == "main.rs" {
            "homography_servo"
        } else {
            "crate"
        };
        let shown = format!("src/{}", parts.join("/"));
        let used = uses.entry(room.clone()).or_default();
        let code = code_of(&fs::read_to_string(&file).unwrap());
        for (first, members) in path_starts(&code) {
            if first == own_prefix || (first == "super" && is_root_file && room != "main.rs") {
                for m in members {
                    let item = if m == "na" && first != "super" {
                        "nalgebra".to_string()
                    } else if rooms.contains(&m) && m != room {
                        if first == "super" {
                            escapes.push(format!("{shown}: `super::{m}` (write `crate::{m}`)"));
                        }
                        m
                    } else {
                        continue;
                    };
                    used.entry(item).or_insert_with(|| shown.clone());
                }
            } else if deps.contains(&first) {
                used.entry(first).or_insert_with(|| shown.clone());
            }
        }
    }
    (uses, escapes)
}

#[test]
fn the_map_lists_every_dependency_and_no_other() {
    let rooms = rooms();
    let deps = dependencies();
    let map = map();
    let (uses, mut problems) = code_uses(&rooms, &deps);
    for room in &rooms {
        if !map.contains_key(room) {
            problems.push(format!("room `{room}` has no row in the Rooms table"));
        }
    }
    let empty = BTreeMap::new();
    for (room, listed) in &map {
        if !rooms.contains(room) {
            problems.push(format!("row `{room}` names no module of src/lib.rs"));
            continue;
        }
        let used = uses.get(room).unwrap_or(&empty);
        for item in listed {
            if !rooms.contains(item) && !deps.contains(item) && item != "nalgebra" {
                problems.push(format!(
                    "row `{room}` lists `{item}`: neither a room nor a dependency"
                ));
            } else if !used.contains_key(item) {
                problems.push(format!(
                    "row `{room}` lists `{item}`, which its code no longer uses"
                ));
            }
        }
        for (item, file) in used {
            if !listed.contains(item) && !EVERYWHERE.contains(&item.as_str()) {
                problems.push(format!(
                    "room `{room}` uses `{item}` ({file}), which its row does not list"
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "docs/architecture.md's Rooms table is not the code's dependency graph:\n  {}",
        problems.join("\n  ")
    );
}

#[test]
fn path_scanning_reads_groups_and_skips_nested_paths() {
    let code = code_of(
        "use crate::{camera::X, homography};\nuse std::image::Y; // crate::sim\nlet a = wgpu::B;\n\
         #[cfg(test)]\nmod tests {\n    use crate::report;\n}\n",
    );
    let starts = path_starts(&code);
    let firsts: Vec<_> = starts.iter().map(|(f, _)| f.as_str()).collect();
    assert_eq!(firsts, ["crate", "std", "wgpu"]);
    assert_eq!(starts[0].1, ["camera", "homography"]);
}
