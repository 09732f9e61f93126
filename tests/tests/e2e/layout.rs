//! The documented architecture is the real one: every workspace member appears in
//! docs/architecture.md's crate table and in README's layout, and nothing else does.

use std::collections::BTreeSet;

use crate::support::workspace_root;

/// The workspace members, as folders, from the root Cargo.toml.
fn members() -> BTreeSet<String> {
    let manifest: toml::Table = std::fs::read_to_string(workspace_root().join("Cargo.toml"))
        .unwrap()
        .parse()
        .unwrap();
    manifest["workspace"]["members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap().to_string())
        .collect()
}

/// Folders named in the layout block of `doc` (the fenced block that starts with `schemas/`):
/// rows whose `/`-terminated first word is a folder with a Cargo.toml.
fn documented_crates(doc: &str) -> BTreeSet<String> {
    let text = std::fs::read_to_string(workspace_root().join(doc)).unwrap();
    let block = text
        .split("```")
        .skip(1)
        .step_by(2)
        .find(|block| block.trim_start().starts_with("schemas/"))
        .unwrap_or_else(|| panic!("{doc} has no fenced layout block"));
    block
        .lines()
        .filter_map(|line| line.split_whitespace().next())
        .filter_map(|word| word.strip_suffix('/'))
        .filter(|folder| workspace_root().join(folder).join("Cargo.toml").is_file())
        .map(str::to_string)
        .collect()
}

#[test]
fn architecture_doc_lists_exactly_the_workspace_crates() {
    let members = members();
    for doc in ["docs/architecture.md", "README.md"] {
        let documented = documented_crates(doc);
        let undocumented: Vec<_> = members.difference(&documented).collect();
        let stale: Vec<_> = documented.difference(&members).collect();
        assert!(
            undocumented.is_empty() && stale.is_empty(),
            "{doc}: members not listed {undocumented:?}, listed but not members {stale:?}"
        );
    }
}

#[test]
fn every_documented_dependency_arrow_is_a_real_dependency() {
    let text = std::fs::read_to_string(workspace_root().join("docs/architecture.md")).unwrap();
    let arrows: Vec<(String, String)> = text
        .lines()
        .filter_map(|line| {
            let (from, to) = line.trim().split_once(" --> ")?;
            Some((from.trim().to_string(), to.trim().to_string()))
        })
        .collect();
    assert!(
        !arrows.is_empty(),
        "docs/architecture.md has no dependency arrows"
    );
    let mut documented = BTreeSet::new();
    for (from, to) in &arrows {
        documented.insert((from.clone(), to.clone()));
    }
    // Every path dependency of every member, as package names.
    let mut real = BTreeSet::new();
    for member in members() {
        let manifest: toml::Table =
            std::fs::read_to_string(workspace_root().join(&member).join("Cargo.toml"))
                .unwrap()
                .parse()
                .unwrap();
        let package = manifest["package"]["name"].as_str().unwrap().to_string();
        if let Some(deps) = manifest.get("dependencies").and_then(|d| d.as_table()) {
            for name in deps.keys().filter(|name| name.starts_with("imp-")) {
                real.insert((package.clone(), name.clone()));
            }
        }
    }
    let missing: Vec<_> = real.difference(&documented).collect();
    let wrong: Vec<_> = documented.difference(&real).collect();
    assert!(
        missing.is_empty() && wrong.is_empty(),
        "docs/architecture.md arrows: missing {missing:?}, not real {wrong:?}"
    );
}

#[test]
fn the_python_pi_shown_in_the_docs_is_the_shipped_example() {
    let example =
        std::fs::read_to_string(workspace_root().join("examples/python-sdk/pi.py")).unwrap();
    // The file after its docstring: what the docs show.
    let code = &example[example.find("import sys").expect("pi.py imports sys")..];
    for doc in ["README.md", "docs/sdk.md"] {
        let text = std::fs::read_to_string(workspace_root().join(doc)).unwrap();
        assert!(
            text.contains(&format!("```python\n{code}```")),
            "{doc} does not show examples/python-sdk/pi.py as it is"
        );
    }
}
