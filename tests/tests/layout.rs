//! The workspace's layout rules (ARCHITECTURE.md), checked on the sources themselves:
//! - no module imports another in a circle, in any crate: every `use` and every path
//!   through `crate::`, `super::` or `self::` (also inside function bodies) is an edge from
//!   the module it stands in to the module it names; `mod x;` declarations are not edges;
//!   `#[cfg(test)]` modules are left out (tests may reach anywhere in their own crate);
//! - no source file over 800 lines outside generated code and tests;
//! - the `dynamocap` binary crate (`host-sim/src`) stays a thin layer, under 2,500 lines;
//! - each crate depends only on the workspace crates ARCHITECTURE.md allows it.
//!
//! Run alone: `cargo test -p dynamocap-tests --test layout -- --nocapture`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use syn::visit::Visit;

/// Most lines of one source file (generated code and tests excepted).
const MAX_FILE_LINES: usize = 800;
/// Most lines of the binary crate's sources.
const MAX_BINARY_LINES: usize = 2_500;

/// The crates' source roots (`src/` directories) and their root file.
fn crate_roots() -> Vec<(String, PathBuf, PathBuf)> {
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut v = Vec::new();
    for (name, dir) in [
        ("dynamocap_estimator", "estimator"),
        ("dynamocap_codegen", "codegen"),
        ("dynamocap_models", "models"),
        ("dynamocap_host", "host-sim/host"),
        ("dynamocap_tests", "tests"),
        ("dynamocap_firmware", "firmware"),
    ] {
        let src = ws.join(dir).join("src");
        v.push((name.to_string(), src.clone(), src.join("lib.rs")));
    }
    let bin = ws.join("host-sim/src");
    v.push(("dynamocap (bin)".into(), bin.clone(), bin.join("main.rs")));
    for entry in std::fs::read_dir(ws.join("firmware/src/bin")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "rs") {
            let name = format!("firmware bin {}", p.file_stem().unwrap().to_string_lossy());
            v.push((name, ws.join("firmware/src"), p));
        }
    }
    v
}

/// One module's outgoing references: target module path -> the file that first names it.
type Edges = BTreeMap<Vec<String>, BTreeMap<Vec<String>, PathBuf>>;

/// Walks a crate from its root file: every module (file or inline, `#[cfg(test)]` left out)
/// and the module paths its `use` trees and paths name.
struct CrateScan {
    modules: BTreeSet<Vec<String>>,
    /// (module, path as written, file), resolved once every module is known.
    refs: Vec<(Vec<String>, Vec<String>, PathBuf)>,
    /// `pub use` items: (module, name it is known by there or `*`, path as written).
    reexports: Vec<(Vec<String>, String, Vec<String>)>,
    /// Items defined in each module (structs, enums, functions, ...): (module, name).
    defined: BTreeSet<(Vec<String>, String)>,
}

fn is_cfg_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("cfg")
            && a.meta.require_list().is_ok_and(|l| {
                let t = l.tokens.to_string();
                t == "test" || t.starts_with("all (test") || t.starts_with("all(test")
            })
    })
}

fn path_attr(attrs: &[syn::Attribute]) -> Option<String> {
    attrs.iter().find_map(|a| match &a.meta {
        syn::Meta::NameValue(nv) if nv.path.is_ident("path") => match &nv.value {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Str(s),
                ..
            }) => Some(s.value()),
            _ => None,
        },
        _ => None,
    })
}

impl CrateScan {
    /// Scans the module in `file` (module path `module`); `dir` is where its child modules'
    /// files are.
    fn scan_file(&mut self, file: &Path, module: Vec<String>, dir: &Path) {
        let text =
            std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let ast = syn::parse_file(&text).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        self.scan_items(&ast.items, file, module, dir);
    }

    fn scan_items(&mut self, items: &[syn::Item], file: &Path, module: Vec<String>, dir: &Path) {
        self.modules.insert(module.clone());
        for item in items {
            match item {
                syn::Item::Mod(m) if is_cfg_test(&m.attrs) => {}
                syn::Item::Mod(m) => {
                    let mut child = module.clone();
                    child.push(m.ident.to_string());
                    let name = m.ident.to_string();
                    if let Some((_, inline)) = &m.content {
                        self.scan_items(inline, file, child, &dir.join(&name));
                    } else if let Some(p) = path_attr(&m.attrs) {
                        let f = file.parent().unwrap().join(p);
                        let d = f.parent().unwrap().to_path_buf();
                        self.scan_file(&f, child, &d);
                    } else if dir.join(format!("{name}.rs")).is_file() {
                        self.scan_file(&dir.join(format!("{name}.rs")), child, &dir.join(&name));
                    } else {
                        let f = dir.join(&name).join("mod.rs");
                        self.scan_file(&f, child, &dir.join(&name));
                    }
                }
                other => {
                    if let Some(name) = item_name(other) {
                        self.defined.insert((module.clone(), name));
                    }
                    let mut v = RefVisitor {
                        scan: self,
                        module: &module,
                        file,
                    };
                    v.visit_item(other);
                }
            }
        }
    }
}

struct RefVisitor<'a> {
    scan: &'a mut CrateScan,
    module: &'a [String],
    file: &'a Path,
}

impl RefVisitor<'_> {
    fn push(&mut self, segs: Vec<String>) {
        self.scan
            .refs
            .push((self.module.to_vec(), segs, self.file.to_path_buf()));
    }

    fn use_tree(&mut self, prefix: &mut Vec<String>, tree: &syn::UseTree) {
        match tree {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                self.use_tree(prefix, &p.tree);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                let mut s = prefix.clone();
                s.push(n.ident.to_string());
                self.push(s);
            }
            syn::UseTree::Rename(r) => {
                let mut s = prefix.clone();
                s.push(r.ident.to_string());
                self.push(s);
            }
            syn::UseTree::Glob(_) => {
                let mut s = prefix.clone();
                s.push("*".into());
                self.push(s);
            }
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.use_tree(prefix, t);
                }
            }
        }
    }
}

impl<'ast> Visit<'ast> for RefVisitor<'_> {
    fn visit_item_mod(&mut self, _: &'ast syn::ItemMod) {
        // inline modules inside items are rare (tests); they are scanned as modules above
    }

    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        let before = self.scan.refs.len();
        self.use_tree(&mut Vec::new(), &u.tree);
        if !matches!(u.vis, syn::Visibility::Inherited) {
            // a re-export: who names this module's item reaches the module that defines it
            let mut names = Vec::new();
            leaf_names(&u.tree, &mut names);
            for ((_, segs, _), name) in self.scan.refs[before..].iter().zip(names) {
                let mut path = segs.clone();
                if path.last().map(String::as_str) == Some("*") {
                    path.pop();
                }
                self.scan.reexports.push((self.module.to_vec(), name, path));
            }
        }
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        let segs: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
        if matches!(
            segs.first().map(String::as_str),
            Some("crate") | Some("super") | Some("self")
        ) {
            self.push(segs);
        }
        syn::visit::visit_path(self, p);
    }

    fn visit_visibility(&mut self, _: &'ast syn::Visibility) {
        // `pub(super)` / `pub(in crate::x)` say who may see an item; they import nothing
    }

    fn visit_attribute(&mut self, _: &'ast syn::Attribute) {
        // doc links and attribute arguments are not imports
    }
}

/// The name an item defines in its module, for the items a path can name.
fn item_name(item: &syn::Item) -> Option<String> {
    Some(match item {
        syn::Item::Struct(i) => i.ident.to_string(),
        syn::Item::Enum(i) => i.ident.to_string(),
        syn::Item::Fn(i) => i.sig.ident.to_string(),
        syn::Item::Const(i) => i.ident.to_string(),
        syn::Item::Static(i) => i.ident.to_string(),
        syn::Item::Type(i) => i.ident.to_string(),
        syn::Item::Trait(i) => i.ident.to_string(),
        syn::Item::Union(i) => i.ident.to_string(),
        syn::Item::Macro(i) => i.ident.as_ref()?.to_string(),
        _ => return None,
    })
}

/// The names a `use` tree's leaves are known by (a glob is `*`), in the tree's order.
fn leaf_names(tree: &syn::UseTree, out: &mut Vec<String>) {
    match tree {
        syn::UseTree::Path(p) => leaf_names(&p.tree, out),
        syn::UseTree::Name(n) => out.push(n.ident.to_string()),
        syn::UseTree::Rename(r) => out.push(r.rename.to_string()),
        syn::UseTree::Glob(_) => out.push("*".into()),
        syn::UseTree::Group(g) => g.items.iter().for_each(|t| leaf_names(t, out)),
    }
}

/// The module a path names, followed through re-exports: a path to an item that its module
/// only re-exports (`pub use child::Item`) names the module the item comes from.
fn resolve(
    scan: &CrateScan,
    from: &[String],
    segs: &[String],
    depth: usize,
) -> Option<Vec<String>> {
    let module = target_module(&scan.modules, from, segs)?;
    if depth > 8 {
        return Some(module);
    }
    // the segment after the module part of the path: the item's name there
    let item = segs
        .iter()
        .skip_while(|s| matches!(s.as_str(), "crate" | "self" | "super"))
        .find(|s| {
            let mut m = module.clone();
            m.push((*s).clone());
            !scan.modules.contains(&m) && !module.ends_with(std::slice::from_ref(*s))
        })
        .cloned();
    let Some(item) = item else {
        return Some(module);
    };
    if scan.defined.contains(&(module.clone(), item.clone())) {
        return Some(module);
    }
    for (m, name, path) in &scan.reexports {
        if *m != module {
            continue;
        }
        if *name == item {
            if let Some(t) = resolve(scan, m, path, depth + 1) {
                return Some(t);
            }
        } else if name == "*" {
            let mut p = path.clone();
            p.push(item.clone());
            if let Some(t) = resolve(scan, m, &p, depth + 1) {
                if t != module {
                    return Some(t);
                }
            }
        }
    }
    Some(module)
}

/// The module a path names: resolved from `crate`, `super`, `self`, or a child module of the
/// module it stands in; the longest prefix that is a module. `None` for other crates.
fn target_module(
    modules: &BTreeSet<Vec<String>>,
    from: &[String],
    segs: &[String],
) -> Option<Vec<String>> {
    let mut base: Vec<String>;
    let mut rest = segs;
    match segs.first().map(String::as_str) {
        Some("crate") => {
            base = Vec::new();
            rest = &segs[1..];
        }
        Some("self") => {
            base = from.to_vec();
            rest = &segs[1..];
        }
        Some("super") => {
            base = from.to_vec();
            while rest.first().map(String::as_str) == Some("super") {
                base.pop();
                rest = &rest[1..];
            }
        }
        Some(first) => {
            let mut child = from.to_vec();
            child.push(first.to_string());
            if !modules.contains(&child) {
                return None;
            }
            base = from.to_vec();
        }
        None => return None,
    }
    let mut best = base.clone();
    for s in rest {
        base.push(s.clone());
        if modules.contains(&base) {
            best = base.clone();
        } else {
            break;
        }
    }
    Some(best)
}

/// Strongly connected components of more than one module (Tarjan).
fn cycles(edges: &Edges) -> Vec<Vec<Vec<String>>> {
    struct T<'a> {
        edges: &'a Edges,
        index: BTreeMap<&'a Vec<String>, usize>,
        low: BTreeMap<&'a Vec<String>, usize>,
        stack: Vec<&'a Vec<String>>,
        on: BTreeSet<&'a Vec<String>>,
        next: usize,
        out: Vec<Vec<Vec<String>>>,
    }
    fn strong<'a>(t: &mut T<'a>, v: &'a Vec<String>) {
        t.index.insert(v, t.next);
        t.low.insert(v, t.next);
        t.next += 1;
        t.stack.push(v);
        t.on.insert(v);
        if let Some(out) = t.edges.get(v) {
            for w in out.keys() {
                let Some((w, _)) = t.edges.get_key_value(w) else {
                    continue;
                };
                if !t.index.contains_key(w) {
                    strong(t, w);
                    let lw = t.low[w];
                    let lv = t.low[v];
                    t.low.insert(v, lv.min(lw));
                } else if t.on.contains(w) {
                    let iw = t.index[w];
                    let lv = t.low[v];
                    t.low.insert(v, lv.min(iw));
                }
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t = T {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !t.index.contains_key(v) {
            strong(&mut t, v);
        }
    }
    t.out
}

fn module_name(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

/// The module graph of one crate from its root file.
fn module_edges(src: &Path, root: &Path) -> Edges {
    let mut scan = CrateScan {
        modules: BTreeSet::new(),
        refs: Vec::new(),
        reexports: Vec::new(),
        defined: BTreeSet::new(),
    };
    let dir = if root
        .file_name()
        .is_some_and(|f| f == "lib.rs" || f == "main.rs")
    {
        src.to_path_buf()
    } else {
        // a binary under src/bin: its modules sit beside it
        root.parent().unwrap().join(root.file_stem().unwrap())
    };
    scan.scan_file(root, Vec::new(), &dir);
    let mut edges: Edges = BTreeMap::new();
    for m in &scan.modules {
        edges.entry(m.clone()).or_default();
    }
    for (from, segs, file) in &scan.refs {
        if let Some(to) = resolve(&scan, from, segs, 0) {
            if &to != from {
                edges
                    .entry(from.clone())
                    .or_default()
                    .entry(to)
                    .or_insert(file.clone());
            }
        }
    }
    edges
}

/// Circles known and not yet removed, each with why it is there and how it goes: the test
/// accepts exactly these member sets (a circle that grows, shrinks or is new fails).
const KNOWN_CIRCLES: [(&str, &[&str], &str); 0] = [];

#[test]
fn no_module_imports_another_in_a_circle() {
    let mut failures = Vec::new();
    for (name, src, root) in crate_roots() {
        let edges = module_edges(&src, &root);
        let n_edges: usize = edges.values().map(|e| e.len()).sum();
        println!("{name}: {} modules, {n_edges} import edges", edges.len());
        for comp in cycles(&edges) {
            let names: Vec<String> = comp.iter().map(|m| module_name(m)).collect();
            if let Some((_, _, why)) = KNOWN_CIRCLES
                .iter()
                .find(|(c, members, _)| *c == name && *members == names.as_slice())
            {
                println!("{name}: known circle {}: {why}", names.join(", "));
                continue;
            }
            let members: BTreeSet<&Vec<String>> = comp.iter().collect();
            let mut why = Vec::new();
            for m in &comp {
                for (to, file) in &edges[m] {
                    if members.contains(to) {
                        why.push(format!(
                            "  {} -> {} (in {})",
                            module_name(m),
                            module_name(to),
                            file.display()
                        ));
                    }
                }
            }
            failures.push(format!(
                "{name}: modules in a circle: {}\n{}",
                comp.iter()
                    .map(|m| module_name(m))
                    .collect::<Vec<_>>()
                    .join(", "),
                why.join("\n")
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Every `.rs` file below `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

fn line_count(p: &Path) -> usize {
    std::fs::read_to_string(p).unwrap().lines().count()
}

#[test]
fn no_source_file_is_over_800_lines() {
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for dir in [
        "estimator/src",
        "codegen/src",
        "models/src",
        "host-sim/src",
        "host-sim/host/src",
        "firmware/src",
        "tests/src",
    ] {
        rust_files(&ws.join(dir), &mut files);
    }
    for f in ["models/build.rs", "firmware/build.rs", "tests/build.rs"] {
        files.push(ws.join(f));
    }
    let mut long: Vec<String> = files
        .iter()
        .map(|f| (f, line_count(f)))
        .filter(|(_, n)| *n > MAX_FILE_LINES)
        .map(|(f, n)| format!("{}: {n} lines", f.display()))
        .collect();
    long.sort();
    println!("{} source files checked", files.len());
    assert!(
        long.is_empty(),
        "over {MAX_FILE_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn the_binary_crate_is_a_thin_layer() {
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    rust_files(&ws.join("host-sim/src"), &mut files);
    let total: usize = files.iter().map(|f| line_count(f)).sum();
    println!("host-sim/src (the dynamocap binary): {total} lines");
    assert!(
        total <= MAX_BINARY_LINES,
        "the binary crate has {total} lines (at most {MAX_BINARY_LINES}): move logic into dynamocap-host"
    );
}

#[test]
fn a_circle_is_found() {
    // the checker itself: a two-module circle and a three-module one, and a clean chain
    let e = |pairs: &[(&str, &str)]| {
        let mut g: Edges = BTreeMap::new();
        for (a, b) in pairs {
            g.entry(vec![a.to_string()])
                .or_default()
                .insert(vec![b.to_string()], PathBuf::new());
            g.entry(vec![b.to_string()]).or_default();
        }
        g
    };
    assert_eq!(cycles(&e(&[("a", "b"), ("b", "a")])).len(), 1);
    assert_eq!(
        cycles(&e(&[("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")]))[0].len(),
        3
    );
    assert!(cycles(&e(&[("a", "b"), ("b", "c"), ("a", "c")])).is_empty());
    let modules: BTreeSet<Vec<String>> =
        [vec![], vec!["io".into()], vec!["io".into(), "trial".into()]]
            .into_iter()
            .collect();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    // `super::row_width` from io::trial names io; `crate::io::trial::Trial` names io::trial
    assert_eq!(
        target_module(&modules, &s(&["io", "trial"]), &s(&["super", "row_width"])),
        Some(s(&["io"]))
    );
    assert_eq!(
        target_module(&modules, &[], &s(&["crate", "io", "trial", "Trial"])),
        Some(s(&["io", "trial"]))
    );
    assert_eq!(target_module(&modules, &[], &s(&["std", "fmt"])), None);
}

/// The workspace crates each crate may depend on (normal, build), as ARCHITECTURE.md's table
/// says; dev-dependencies are free.
const ALLOWED_DEPENDENCIES: [(&str, &[&str], &[&str]); 7] = [
    ("estimator", &[], &[]),
    ("codegen", &["dynamocap-estimator"], &[]),
    ("models", &["dynamocap-estimator"], &["dynamocap-codegen"]),
    (
        "host-sim/host",
        &["dynamocap-estimator", "dynamocap-codegen"],
        &[],
    ),
    (
        "host-sim",
        &[
            "dynamocap-host",
            "dynamocap-codegen",
            "dynamocap-estimator",
            "dynamocap-firmware",
        ],
        &[],
    ),
    (
        "firmware",
        &["dynamocap-estimator"],
        &["dynamocap-codegen", "dynamocap-host", "dynamocap-estimator"],
    ),
    (
        "tests",
        &[
            "dynamocap-estimator",
            "dynamocap-codegen",
            "dynamocap-host",
            "dynamocap-models",
        ],
        &["dynamocap-codegen"],
    ),
];

/// The workspace crates a manifest table (`dependencies`, `build-dependencies`) names.
fn workspace_deps(manifest: &toml::Value, table: &str) -> BTreeSet<String> {
    manifest
        .get(table)
        .and_then(|t| t.as_table())
        .map(|t| {
            t.keys()
                .filter(|k| k.starts_with("dynamocap-"))
                .cloned()
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn crates_depend_only_downward() {
    let ws = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut failures = Vec::new();
    for (dir, normal, build) in ALLOWED_DEPENDENCIES {
        let path = ws.join(dir).join("Cargo.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let manifest: toml::Value = toml::from_str(&text).unwrap();
        for (table, allowed) in [("dependencies", normal), ("build-dependencies", build)] {
            for dep in workspace_deps(&manifest, table) {
                if !allowed.contains(&dep.as_str()) {
                    failures.push(format!(
                        "{}: [{table}] {dep} is not allowed",
                        path.display()
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}
