//! The documentation as a reader relies on it: docs/commands.md has a section for every command
//! the binary has, and no file of the repository refers to files outside it or to how the
//! project was made.

use std::path::{Path, PathBuf};

mod common;
use common::{flex, root};

#[test]
fn every_command_is_documented() {
    let o = flex(&["--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    let commands: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert!(commands.len() >= 11, "{help}");
    let doc = std::fs::read_to_string(root().join("docs/commands.md")).unwrap();
    for c in commands {
        assert!(
            doc.contains(&format!("## `flex {c}`")),
            "docs/commands.md has no section for `flex {c}`"
        );
    }
}

/// Text files of the repository (what git would track: no build output, no VCS data).
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name == "target" || name.starts_with('.') && name != ".ci" {
            continue;
        }
        if p.is_dir() {
            files(&p, out);
        } else if ["rs", "md", "toml", "sh", "expected"]
            .iter()
            .any(|x| p.extension().is_some_and(|e| e == *x))
            || p.parent()
                .and_then(Path::file_name)
                .is_some_and(|d| d == ".ci")
        {
            out.push(p);
        }
    }
}

#[test]
fn the_repository_stands_alone() {
    let mut all = Vec::new();
    files(&root(), &mut all);
    assert!(all.len() > 50, "{} files", all.len());
    // Assembled so that this file does not match itself.
    let outside = [
        format!("{}{}", "/wo", "rk/"),
        format!("{}{}", "shared", "/"),
        format!("{}{}", "/ho", "me/"),
    ];
    let jargon = [format!("{} {}", "the", "brief"), format!("{}'s", "issue")];
    let mut bad = Vec::new();
    for f in &all {
        let text = std::fs::read_to_string(f).unwrap_or_default();
        for (n, line) in text.lines().enumerate() {
            let lower = line.to_lowercase();
            let numbered = |word: &str| {
                lower.match_indices(word).any(|(i, _)| {
                    lower[i + word.len()..]
                        .chars()
                        .next()
                        .is_some_and(|c| c.is_ascii_digit())
                })
            };
            if outside.iter().any(|s| line.contains(s.as_str()))
                || jargon.iter().any(|s| lower.contains(s.as_str()))
                || numbered(&format!("{} ", "issue"))
                || numbered(&format!("{} ", "session"))
            {
                bad.push(format!("{}:{}: {line}", f.display(), n + 1));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
