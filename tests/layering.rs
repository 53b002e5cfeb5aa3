//! The library's layering is one-way: every top-level module may use only modules of a lower
//! layer (`docs/ARCHITECTURE.md` draws the picture). Reads `src/` as text, so a new
//! `crate::x` reference that points upwards or sideways fails here.

use std::collections::BTreeMap;
use std::path::Path;

/// Layer of each top-level module: a module may refer only to strictly lower layers.
const LAYERS: &[(&str, u32)] = &[
    ("config", 0),
    ("geo", 0),
    ("geodesy", 1),
    ("terrain", 1),
    ("rcs", 1),
    ("radar", 2),
    ("kinematics", 2),
    ("autopilot", 2),
    ("certify", 3),
    ("planner", 4),
    ("mpc", 5),
    ("sim", 6),
    ("ros", 7),
    ("report", 8),
    ("app", 9),
];

fn rust_files(p: &Path, out: &mut Vec<std::path::PathBuf>) {
    if p.is_dir() {
        for e in std::fs::read_dir(p).unwrap() {
            rust_files(&e.unwrap().path(), out);
        }
    } else if p.extension().is_some_and(|e| e == "rs") {
        out.push(p.to_path_buf());
    }
}

/// Every `crate::name` a module's files mention, with the file that mentions it.
fn references(src: &Path, module: &str) -> BTreeMap<String, String> {
    let mut files = Vec::new();
    let dir = src.join(module);
    if dir.is_dir() {
        rust_files(&dir, &mut files);
    }
    let single = src.join(format!("{module}.rs"));
    if single.is_file() {
        files.push(single);
    }
    assert!(!files.is_empty(), "module {module} has no source file");
    let mut refs = BTreeMap::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, _) in text.match_indices("crate::") {
            let name: String = text[i + 7..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() && name != module {
                refs.entry(name).or_insert_with(|| f.display().to_string());
            }
        }
        // `use crate::{a, b}` groups.
        for (i, _) in text.match_indices("crate::{") {
            let group: String = text[i + 8..].chars().take_while(|c| *c != '}').collect();
            for part in group.split(',') {
                let name: String = part
                    .trim()
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() && name != module {
                    refs.entry(name).or_insert_with(|| f.display().to_string());
                }
            }
        }
    }
    refs
}

#[test]
fn every_top_level_module_has_a_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    for line in lib.lines() {
        if let Some(rest) = line.trim().strip_prefix("pub mod ") {
            let name = rest.trim_end_matches(';');
            assert!(
                LAYERS.iter().any(|(m, _)| *m == name),
                "module {name} is declared in lib.rs but has no layer in tests/layering.rs"
            );
        }
    }
}

#[test]
fn modules_use_only_lower_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let rank = |m: &str| LAYERS.iter().find(|(n, _)| *n == m).map(|(_, r)| *r);
    let mut bad = Vec::new();
    for (module, layer) in LAYERS {
        for (dep, file) in references(&src, module) {
            match rank(&dep) {
                Some(r) if r < *layer => {}
                Some(r) => bad.push(format!(
                    "{module} (layer {layer}) uses {dep} (layer {r}) in {file}"
                )),
                None => bad.push(format!("{module} uses unknown module {dep} in {file}")),
            }
        }
    }
    assert!(bad.is_empty(), "layering violations:\n{}", bad.join("\n"));
}
