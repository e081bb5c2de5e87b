//! The library's modules import each other without a circle: data flows one way, from the
//! lower layers (geometry, textures, the scene's data) to the upper ones (render, job, the
//! reference set).
//!
//! Reads every `src/**/*.rs` of the library (without compiling it), collects each file's paths
//! into the crate (`crate::x`, `super::x`, `self::x`, a child module's name, `use` groups
//! `crate::{a, b::c}`, and `crate::name!` macros by the module that defines them) outside
//! comments and string literals, and asserts that the graph of top-level modules, with
//! `scene`'s submodules as nodes of their own, has no cycle; a failure prints the cycle and the
//! line where each of its imports stands. Items under `#[cfg(test)]` (unit tests, and the
//! files of `#[cfg(test)] mod x;`) are left out: like the integration tests, they may use any
//! module, e.g. [`refray::testing`]'s helpers, which themselves stand above the library. `validation/check_imports.py` guards the Python side
//! the same way.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// A token and its line.
type Token = (String, usize);

/// A module path inside the crate (`["scene", "xml", "shapes"]`); empty for the crate root.
type ModPath = Vec<String>;

/// Every `.rs` file under `dir`, sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module a library file defines: `a/b.rs` and `a/b/mod.rs` are `a::b`, `lib.rs` the root.
fn module_of(src: &Path, file: &Path) -> ModPath {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: ModPath = rel
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.strip_suffix(".rs").unwrap();
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_owned());
    }
    parts
}

/// `text` with comments, string and character literals blanked out (newlines kept, so line
/// numbers stay right).
fn code_only(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let blank = |ch: char| if ch == '\n' { '\n' } else { ' ' };
    let mut i = 0;
    while i < c.len() {
        if c[i] == '/' && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c[i] == '/' && c.get(i + 1) == Some(&'*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (c.get(i + 1) == Some(&'"') || c.get(i + 1) == Some(&'#'))
            && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'))
        {
            // A raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= c.len() {
                    break;
                }
                if c[j] == '"' && (1..=hashes).all(|k| c.get(j + k) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &ch in &c[i..j.min(c.len())] {
                out.push(blank(ch));
            }
            i = j;
        } else if c[i] == '"' {
            out.push(' ');
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if i < c.len() {
                    out.push(blank(c[i]));
                    i += 1;
                }
            }
            out.push(' ');
            i += 1;
        } else if c[i] == '\'' {
            // A character literal ('x', '\n', '\u{..}'), or else a lifetime.
            let end = if c.get(i + 1) == Some(&'\\') {
                (i + 2..c.len()).find(|&j| c[j] == '\'')
            } else if c.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    for _ in i..=e {
                        out.push(' ');
                    }
                    i = e + 1;
                }
                None => {
                    out.push('\'');
                    i += 1;
                }
            }
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// One path into the crate found in a file: its segments and the line it starts on.
#[derive(Debug)]
struct Reference {
    path: Vec<String>,
    line: usize,
}

/// Splits code into identifier and `::`, `{`, `}`, `,`, `!` tokens with their lines.
fn tokens(code: &str) -> Vec<Token> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < c.len() {
        let ch = c[i];
        if ch == '\n' {
            line += 1;
            i += 1;
        } else if ch.is_alphanumeric() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push((c[start..i].iter().collect(), line));
        } else if ch == ':' && c.get(i + 1) == Some(&':') {
            out.push(("::".into(), line));
            i += 2;
        } else {
            if "{},!;".contains(ch) {
                out.push((ch.to_string(), line));
            } else if !ch.is_whitespace() {
                out.push(("·".into(), line));
            }
            i += 1;
        }
    }
    out
}

/// The tokens of `t` with every item under `#[cfg(test)]` removed (to its `;` or the end of
/// its `{ … }` block), and the names of the modules such items declare (`mod x;`).
fn without_test_items(t: Vec<Token>) -> (Vec<Token>, BTreeSet<String>) {
    let is = |i: usize, s: &str| t.get(i).is_some_and(|(x, _)| x == s);
    let mut out = Vec::with_capacity(t.len());
    let mut test_mods = BTreeSet::new();
    let mut i = 0;
    while i < t.len() {
        // `#[cfg(test)]` reads as `· · cfg · test · ·` (punctuation other than `{},!;` is `·`).
        let cfg_test = is(i, "·")
            && is(i + 1, "·")
            && is(i + 2, "cfg")
            && is(i + 3, "·")
            && is(i + 4, "test")
            && is(i + 5, "·")
            && is(i + 6, "·");
        if !cfg_test {
            out.push(t[i].clone());
            i += 1;
            continue;
        }
        let mut j = i + 7;
        if is(j, "mod") && is(j + 2, ";") {
            test_mods.insert(t[j + 1].0.clone());
        }
        while j < t.len() && !is(j, ";") && !is(j, "{") {
            j += 1;
        }
        if is(j, "{") {
            let mut depth = 0;
            while j < t.len() {
                if is(j, "{") {
                    depth += 1;
                } else if is(j, "}") {
                    depth -= 1;
                    if depth == 0 {
                        break;
                    }
                }
                j += 1;
            }
        }
        i = j + 1;
    }
    (out, test_mods)
}

/// The paths that start at token `at` (`a::b::{c, d::e}` gives `a::b::c` and `a::b::d::e`);
/// returns them and the index after the path.
fn paths_at(t: &[Token], mut at: usize, prefix: Vec<String>) -> (Vec<Vec<String>>, usize) {
    let mut path = prefix;
    loop {
        match t.get(at).map(|(s, _)| s.as_str()) {
            Some("{") => {
                let mut all = Vec::new();
                at += 1;
                loop {
                    match t.get(at).map(|(s, _)| s.as_str()) {
                        None => return (all, at),
                        Some("}") => return (all, at + 1),
                        Some(",") => at += 1,
                        _ => {
                            let (more, next) = paths_at(t, at, path.clone());
                            all.extend(more);
                            at = next.max(at + 1);
                        }
                    }
                }
            }
            Some(s) if s.chars().all(|c| c.is_alphanumeric() || c == '_') => {
                path.push(s.to_owned());
                at += 1;
                if t.get(at).map(|(s, _)| s.as_str()) == Some("::") {
                    at += 1;
                } else {
                    return (vec![path], at);
                }
            }
            _ => return (vec![path], at),
        }
    }
}

/// Every path in `code` that may lead into the crate: those starting with `crate`, `super`,
/// `self` or a name in `children` (a child module of the file's own), and `crate::name!`.
fn references(t: &[Token], children: &BTreeSet<String>) -> Vec<Reference> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let (s, line) = (&t[i].0, t[i].1);
        let starts = matches!(s.as_str(), "crate" | "super" | "self") || children.contains(s);
        let after_colons = i > 0 && t[i - 1].0 == "::";
        if starts && !after_colons && t.get(i + 1).is_some_and(|(s, _)| s == "::") {
            let (paths, next) = paths_at(t, i, Vec::new());
            for path in paths {
                out.push(Reference { path, line });
            }
            i = next.max(i + 1);
        } else {
            i += 1;
        }
    }
    out
}

/// The node of the graph a module belongs to: its top-level module, or `scene::x` for a
/// module in `scene`'s submodule `x`.
fn node_of(module: &[String], modules: &BTreeSet<ModPath>) -> Option<String> {
    match module {
        [] => None,
        [scene, sub, ..] if scene == "scene" && modules.contains(&module[..2].to_vec()) => {
            Some(format!("scene::{sub}"))
        }
        [top, ..] => Some(top.clone()),
    }
}

/// Where a path written in `module` leads: the longest prefix that names a module (or, for a
/// macro, the module that exports it).
fn target(
    module: &[String],
    path: &[String],
    modules: &BTreeSet<ModPath>,
    macros: &HashMap<String, ModPath>,
) -> Option<ModPath> {
    let mut abs: ModPath = module.to_vec();
    let mut rest = path;
    match rest.first().map(String::as_str) {
        Some("crate") => {
            abs.clear();
            rest = &rest[1..];
        }
        Some("self") => rest = &rest[1..],
        _ => {}
    }
    while rest.first().map(String::as_str) == Some("super") {
        abs.pop()?;
        rest = &rest[1..];
    }
    if abs.is_empty()
        && rest.len() == 1
        && let Some(m) = macros.get(&rest[0])
    {
        return Some(m.clone());
    }
    let mut found = None;
    for seg in rest {
        abs.push(seg.clone());
        if modules.contains(&abs) {
            found = Some(abs.clone());
        } else {
            break;
        }
    }
    found
}

/// A cycle of `graph` (first node = last), or `None`.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        name: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        open: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        open.push(name.to_owned());
        for dep in graph.get(name).into_iter().flatten() {
            if let Some(at) = open.iter().position(|n| n == dep) {
                let mut cycle = open[at..].to_vec();
                cycle.push(dep.clone());
                return Some(cycle);
            }
            if !done.contains(dep)
                && let Some(c) = visit(dep, graph, open, done)
            {
                return Some(c);
            }
        }
        open.pop();
        done.insert(name.to_owned());
        None
    }
    let mut done = BTreeSet::new();
    for name in graph.keys() {
        if !done.contains(name)
            && let Some(c) = visit(name, graph, &mut Vec::new(), &mut done)
        {
            return Some(c);
        }
    }
    None
}

/// The module graph of the library: node → the nodes it imports, and where each import stands.
type Graph = (
    BTreeMap<String, BTreeSet<String>>,
    BTreeMap<(String, String), String>,
);

fn module_graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    // `main.rs` is the binary, which reaches the library as `refray::`.
    files.retain(|f| f.strip_prefix(src).unwrap() != Path::new("main.rs"));
    let mut texts: Vec<(PathBuf, ModPath, Vec<Token>)> = Vec::new();
    let mut test_only: BTreeSet<ModPath> = BTreeSet::new();
    for f in &files {
        let module = module_of(src, f);
        let (t, test_mods) =
            without_test_items(tokens(&code_only(&std::fs::read_to_string(f).unwrap())));
        for m in test_mods {
            let mut child = module.clone();
            child.push(m);
            test_only.insert(child);
        }
        texts.push((f.clone(), module, t));
    }
    texts.retain(|(_, m, _)| !test_only.iter().any(|t| m.starts_with(t)));
    let modules: BTreeSet<ModPath> = texts.iter().map(|(_, m, _)| m.clone()).collect();
    // `#[macro_export]` macros live at the crate root; charge them to their module.
    let mut macros = HashMap::new();
    for (_, module, t) in &texts {
        for w in t.windows(3) {
            if w[0].0 == "macro_rules" && w[1].0 == "!" {
                macros.insert(w[2].0.clone(), module.clone());
            }
        }
    }
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut where_ = BTreeMap::new();
    for (file, module, t) in &texts {
        let Some(from) = node_of(module, &modules) else {
            continue;
        };
        graph.entry(from.clone()).or_default();
        let children: BTreeSet<String> = modules
            .iter()
            .filter(|m| m.len() == module.len() + 1 && m.starts_with(module))
            .map(|m| m.last().unwrap().clone())
            .collect();
        for r in references(t, &children) {
            let Some(to) = target(module, &r.path, &modules, &macros) else {
                continue;
            };
            let Some(to) = node_of(&to, &modules) else {
                continue;
            };
            if to != from {
                where_.entry((from.clone(), to.clone())).or_insert_with(|| {
                    format!(
                        "{}:{} ({})",
                        file.strip_prefix(src).unwrap().display(),
                        r.line,
                        r.path.join("::")
                    )
                });
                graph.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    (graph, where_)
}

#[test]
fn modules_import_each_other_without_a_cycle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let (graph, where_) = module_graph(&src);
    // The reader must see the imports that are there, or an empty graph would pass.
    for (from, to) in [
        ("render", "scene"),
        ("scene::xml", "scene::anchor"),
        ("job", "console"),
    ] {
        assert!(
            graph[from].contains(to),
            "the reader missed {from} → {to}: {:?}",
            graph[from]
        );
    }
    if let Some(cycle) = find_cycle(&graph) {
        let steps: Vec<String> = cycle
            .windows(2)
            .map(|w| {
                format!(
                    "  {} → {} at {}",
                    w[0],
                    w[1],
                    where_[&(w[0].clone(), w[1].clone())]
                )
            })
            .collect();
        panic!("import cycle {}:\n{}", cycle.join(" → "), steps.join("\n"));
    }
}

#[test]
fn the_reader_finds_a_planted_cycle() {
    let dir = std::env::temp_dir().join(format!("refray-module-graph-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("b")).unwrap();
    std::fs::write(dir.join("lib.rs"), "pub mod a;\npub mod b;\npub mod d;\n").unwrap();
    std::fs::write(
        dir.join("a.rs"),
        "// use crate::b; in a comment\nconst S: &str = \"crate::b::X\";\nuse crate::{b::c::Y, a};\n",
    )
    .unwrap();
    std::fs::write(dir.join("b/mod.rs"), "pub mod c;\n").unwrap();
    std::fs::create_dir_all(dir.join("b/c")).unwrap();
    std::fs::write(dir.join("b/c/more.rs"), "use crate::d;\n").unwrap();
    std::fs::write(dir.join("d.rs"), "use crate::b;\n").unwrap();
    std::fs::write(
        dir.join("b/c.rs"),
        "fn f<'a>(x: &'a u8) { super::super::a::g(); }\n\
         #[cfg(test)]\nmod tests { use crate::d; }\n#[cfg(test)]\nmod more;\n",
    )
    .unwrap();
    let (graph, _) = module_graph(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(graph["a"], BTreeSet::from(["b".to_owned()]));
    // Test-only items (b::c's `mod tests`, the file of `mod more;`) do not import d.
    assert_eq!(graph["b"], BTreeSet::from(["a".to_owned()]));
    assert_eq!(graph["d"], BTreeSet::from(["b".to_owned()]));
    assert_eq!(
        find_cycle(&graph),
        Some(vec!["a".to_owned(), "b".to_owned(), "a".to_owned()])
    );
}
