//! Tidy: the repository's documentation stands alone (in the manner of rust-analyzer's tidy
//! tests; std only, a fraction of a second).
//!
//! The test walks the repository (the parent of this crate) over every `*.rs`, `*.md`, `*.toml`,
//! `*.sh`, `*.sbatch` and `*.py` file. It skips `.git`, build output (directories whose name
//! starts with `target`), Python virtual environments (`.venv*`) and `__pycache__`, the study's
//! output at the root (`results`, `results-quick`) and any
//! directory with a `.git` entry of its own (another checkout or worktree inside this one). It
//! fails, listing every offence as `FILE:LINE: …`, on
//!
//! 1. **a Markdown file that is not there.** A mention is a run of path characters
//!    (`A–Z a–z 0–9 _ . / -`) ending in `.md` at a word boundary. It is looked up relative to the
//!    mentioning file's directory, then to its package's (the nearest directory above it with a
//!    `Cargo.toml`: what `env!("CARGO_MANIFEST_DIR")` paths are relative to), then to the
//!    repository root, and must exist inside the repository. So code names a document by its path from the root
//!    (`docs/derivations.md`); a bare name is accepted only for a file next to the mentioning
//!    one (a page of `docs/` naming another) or at the root (`README.md`). Not checked: URLs
//!    (`…://…`), globs (`*.md`) and the report the tools write ([`GENERATED`]).
//! 2. **a section that is not there.** A citation is a mention followed by `§N` or `§N.M`
//!    (whitespace, a closing backtick or a line break with its comment leader may come between),
//!    and may go on as a list: `docs/derivations.md §6.7, §6.8 and §6.9`, `§3–§5`. It names
//!    the section whose heading starts with that number (`## 6. …`, `### 6.7 …`; headings in
//!    code blocks do not count). In a Markdown file a `§N` that follows no file name cites that
//!    same file; elsewhere it is left alone (it may cite the paper).
//! 3. **an anchor that is not there**: `docs/experiments.md#cart-pole`, and in a Markdown file
//!    `](#anchor)`, must name an `<a id="…">` (or `name`) of the file or the GitHub slug of one
//!    of its headings.
//! 4. **any mention of the `shared` directory next to the repository** (the design notes and
//!    data that live outside it), written as the parent-relative path [`OUTSIDE`] or as one of
//!    its folders ([`OUTSIDE_FOLDERS`]).

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

/// Extensions of the files that are read.
const EXTENSIONS: [&str; 6] = ["rs", "md", "toml", "sh", "sbatch", "py"];

/// Markdown files the tools write rather than the repository holds (`cargo xtask report` writes
/// `OUT/report.md`, by default `results/report.md` or `results-quick/report.md`).
const GENERATED: [&str; 4] = [
    "report.md",
    "OUT/report.md",
    "results/report.md",
    "results-quick/report.md",
];

/// The path that leads out of the repository to the design notes (split so that this file
/// does not mention it).
const OUTSIDE: &str = concat!("..", "/shared");

/// The folders of that directory, named without the parent step (its fixtures, data, design
/// notes and paper): a mention is still a pointer outside the repository (split as [`OUTSIDE`]
/// is).
const OUTSIDE_FOLDERS: [&str; 4] = [
    concat!("shared", "/fixtures/"),
    concat!("shared", "/data/"),
    concat!("shared", "/design/"),
    concat!("shared", "/paper/"),
];

/// Directories of the root that hold study output.
const OUTPUT_DIRS: [&str; 2] = ["results", "results-quick"];

#[test]
fn documentation_references_resolve_inside_the_repository() {
    let root = repository_root();
    let mut files = Vec::new();
    collect(&root, &root, &mut files);
    assert!(
        files.iter().any(|f| f.ends_with("README.md")),
        "the walk from {} found no README.md",
        root.display()
    );
    let mut docs = Docs::default();
    let mut offences = Vec::new();
    for file in &files {
        let Ok(text) = std::fs::read_to_string(file) else {
            continue;
        };
        check_file(&root, file, &text, &mut docs, &mut offences);
    }
    offences.sort_by_key(|o| {
        let mut parts = o.splitn(3, ':');
        let file = parts.next().unwrap_or_default().to_string();
        let line: usize = parts.next().and_then(|l| l.parse().ok()).unwrap_or(0);
        (file, line, o.clone())
    });
    offences.dedup();
    assert!(
        offences.is_empty(),
        "{} reference(s) that do not resolve inside the repository \
         (the citation rules are at the top of xtask/tests/tidy.rs):\n{}",
        offences.len(),
        offences.join("\n")
    );
}

#[test]
fn headings_slugs_and_citations_are_read_as_documented() {
    let doc = "# Title\n\n<a id=\"first\"></a>\n## 1. Fleet kernel (fleet-coreg)\n### 1.2 `x` and y\n\
               ```\n## 9. not a heading\n```\n## Same\n## Same\n";
    let parsed = Parsed::from_text(doc);
    assert_eq!(
        parsed.sections,
        BTreeSet::from(["1".to_string(), "1.2".to_string()])
    );
    for anchor in [
        "first",
        "title",
        "1-fleet-kernel-fleet-coreg",
        "12-x-and-y",
        "same",
        "same-1",
    ] {
        assert!(parsed.anchors.contains(anchor), "{anchor} missing");
    }
    // Built with concat! so that the scan of this file does not meet these names.
    let text = concat!(
        "see docs/x",
        ".md §3, §4.1 and §5–§6 or docs/y",
        ".md\n//! §7; not §8"
    );
    let found_mentions = mentions(text);
    let found: Vec<(&str, Vec<&str>)> = found_mentions
        .iter()
        .map(|m| {
            (
                m.path.as_str(),
                m.sections.iter().map(|(s, _)| s.as_str()).collect(),
            )
        })
        .collect();
    assert_eq!(
        found,
        vec![
            (concat!("docs/x", ".md"), vec!["3", "4.1", "5", "6"]),
            (concat!("docs/y", ".md"), vec!["7"])
        ]
    );
    assert!(mentions("https://example.org/a/README.md and *.md").is_empty());
}

fn repository_root() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest
        .parent()
        .expect("xtask lives inside the repository")
        .canonicalize()
        .expect("the repository root exists")
}

fn collect(root: &Path, dir: &Path, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.filter_map(|e| e.ok()).collect();
    entries.sort_by_key(|e| e.file_name());
    for entry in entries {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        if kind.is_dir() {
            let skip = name == ".git"
                || name.starts_with("target")
                || name.starts_with(".venv")
                || name == "__pycache__"
                || (dir == root && OUTPUT_DIRS.contains(&name.as_str()))
                || path.join(".git").exists();
            if !skip {
                collect(root, &path, files);
            }
        } else if kind.is_file()
            && path
                .extension()
                .is_some_and(|e| EXTENSIONS.contains(&e.to_string_lossy().as_ref()))
        {
            files.push(path);
        }
    }
}

/// A mention of a Markdown file, with the sections and the anchor it cites.
#[derive(Debug)]
struct Mention {
    path: String,
    /// Byte offset of the mention.
    at: usize,
    /// Cited sections and the byte offsets of their `§`.
    sections: Vec<(String, usize)>,
    anchor: Option<String>,
}

fn is_path_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '/' | '-')
}

fn is_word_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Every mention of a `.md` file in `text`, with what follows it.
fn mentions(text: &str) -> Vec<Mention> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(found) = text[from..].find(".md") {
        let end = from + found + 3;
        from = end;
        if text[end..].chars().next().is_some_and(is_word_char) {
            continue;
        }
        let start = text[..end]
            .char_indices()
            .rev()
            .take_while(|&(_, c)| is_path_char(c))
            .last()
            .map_or(end, |(i, _)| i);
        let path = &text[start..end];
        let before = text[..start].chars().next_back();
        let stem = path.rsplit('/').next().unwrap_or("");
        if stem == ".md"
            || before == Some('*')
            || path.starts_with("//")
            || text[..start].ends_with(':')
        {
            continue;
        }
        let anchor = text[end..].strip_prefix('#').map(|rest| {
            rest.chars()
                .take_while(|&c| is_word_char(c) || c == '-')
                .collect::<String>()
        });
        let sections = if anchor.is_some() {
            Vec::new()
        } else {
            section_list(text, end)
        };
        out.push(Mention {
            path: path.to_string(),
            at: start,
            sections,
            anchor,
        });
    }
    out
}

/// The position after whitespace (and, across a line break, a comment leader) from `at`.
fn skip_space(text: &str, mut at: usize) -> usize {
    loop {
        let rest = &text[at..];
        let trimmed = rest.trim_start_matches([' ', '\t', '\u{a0}', '\r']);
        at += rest.len() - trimmed.len();
        if let Some(next_line) = trimmed.strip_prefix('\n') {
            let leader = next_line.trim_start_matches([' ', '\t', '/', '!', '#', '*']);
            at += 1 + next_line.len() - leader.len();
        } else {
            return at;
        }
    }
}

/// A section number `N` or `N.M…` right after a `§` at `at` (the position of `§`).
fn section_at(text: &str, at: usize) -> Option<(String, usize)> {
    let rest = text[at..].strip_prefix('§')?.as_bytes();
    let mut len = 0;
    while len < rest.len() {
        let dot_then_digit =
            rest[len] == b'.' && len > 0 && rest.get(len + 1).is_some_and(u8::is_ascii_digit);
        if rest[len].is_ascii_digit() || dot_then_digit {
            len += 1;
        } else {
            break;
        }
    }
    (len > 0).then(|| (String::from_utf8_lossy(&rest[..len]).into_owned(), at))
}

/// The sections cited after a mention that ends at `end`: `§N` and any list that continues it.
fn section_list(text: &str, end: usize) -> Vec<(String, usize)> {
    let mut at = end;
    if text[at..].starts_with('`') {
        at += 1;
    }
    at = skip_space(text, at);
    let Some(first) = section_at(text, at) else {
        return Vec::new();
    };
    let mut sections = vec![first];
    loop {
        let last = sections.last().expect("one section at least");
        let mut next = last.1 + '§'.len_utf8() + last.0.len();
        let mut joined = false;
        loop {
            next = skip_space(text, next);
            let rest = &text[next..];
            let Some(sep) = [",", "and", "or", "–", "—", "-", "to", "&"]
                .into_iter()
                .find(|s| rest.starts_with(s))
            else {
                break;
            };
            next += sep.len();
            joined = true;
        }
        match section_at(text, next) {
            Some(s) if joined => sections.push(s),
            _ => return sections,
        }
    }
}

/// Sections and anchors of one Markdown file.
#[derive(Debug, Default)]
struct Parsed {
    sections: BTreeSet<String>,
    anchors: BTreeSet<String>,
}

impl Parsed {
    fn from_text(text: &str) -> Self {
        let mut parsed = Parsed::default();
        let mut slugs: HashMap<String, usize> = HashMap::new();
        let mut fenced = false;
        for line in text.lines() {
            let trimmed = line.trim_start();
            if trimmed.starts_with("```") || trimmed.starts_with("~~~") {
                fenced = !fenced;
                continue;
            }
            if fenced {
                continue;
            }
            for key in ["id=\"", "name=\"", "id='", "name='"] {
                let mut rest = line;
                while let Some(i) = rest.find(key) {
                    rest = &rest[i + key.len()..];
                    let quote = if key.ends_with('"') { '"' } else { '\'' };
                    if let Some(j) = rest.find(quote) {
                        parsed.anchors.insert(rest[..j].to_string());
                    }
                }
            }
            let level = trimmed.chars().take_while(|&c| c == '#').count();
            let Some(title) = trimmed[level..].strip_prefix(' ') else {
                continue;
            };
            if level == 0 || level > 6 {
                continue;
            }
            let title = title.trim().trim_end_matches('#').trim();
            let number: String = title
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            let after = title[number.len()..].chars().next();
            let number = number.trim_end_matches('.');
            if !number.is_empty() && after.is_none_or(|c| c == ' ' || c == '.') {
                parsed.sections.insert(number.to_string());
            }
            let slug: String = title
                .to_lowercase()
                .chars()
                .filter(|&c| c.is_alphanumeric() || c == ' ' || c == '-' || c == '_')
                .map(|c| if c == ' ' { '-' } else { c })
                .collect();
            let seen = slugs.entry(slug.clone()).or_insert(0);
            let unique = if *seen == 0 {
                slug
            } else {
                format!("{slug}-{seen}")
            };
            *seen += 1;
            parsed.anchors.insert(unique);
        }
        parsed
    }
}

/// The Markdown files read so far, parsed once each.
#[derive(Default)]
struct Docs {
    parsed: HashMap<PathBuf, Parsed>,
}

impl Docs {
    fn get(&mut self, path: &Path) -> &Parsed {
        self.parsed.entry(path.to_path_buf()).or_insert_with(|| {
            Parsed::from_text(&std::fs::read_to_string(path).unwrap_or_default())
        })
    }
}

fn line_of(text: &str, at: usize) -> usize {
    text[..at].matches('\n').count() + 1
}

/// The file a mention names, if it exists inside the repository.
fn resolve(root: &Path, dir: &Path, mention: &str) -> Option<PathBuf> {
    if mention.starts_with('/') {
        return None;
    }
    let package = dir
        .ancestors()
        .take_while(|d| d.starts_with(root))
        .find(|d| d.join("Cargo.toml").is_file())
        .unwrap_or(root);
    [dir, package, root]
        .into_iter()
        .filter_map(|base| base.join(mention).canonicalize().ok())
        .find(|p| p.is_file() && p.starts_with(root))
}

fn check_file(root: &Path, file: &Path, text: &str, docs: &mut Docs, offences: &mut Vec<String>) {
    let shown = file
        .strip_prefix(root)
        .unwrap_or(file)
        .display()
        .to_string();
    let dir = file.parent().unwrap_or(root);
    let mut offence = |at: usize, message: String| {
        offences.push(format!("{shown}:{}: {message}", line_of(text, at)));
    };
    let mut cited = BTreeSet::new();
    for m in mentions(text) {
        cited.extend(m.sections.iter().map(|(_, at)| *at));
        if GENERATED.contains(&m.path.as_str()) {
            continue;
        }
        let Some(target) = resolve(root, dir, &m.path) else {
            let hint = if !m.path.contains('/') && root.join("docs").join(&m.path).is_file() {
                format!(" (did you mean docs/{}?)", m.path)
            } else {
                String::new()
            };
            offence(
                m.at,
                format!(
                    "`{}` is not a file of the repository (looked up next to this file, in its \
                     package and at the root){hint}",
                    m.path
                ),
            );
            continue;
        };
        let parsed = docs.get(&target);
        for (section, at) in &m.sections {
            if !parsed.sections.contains(section) {
                offence(*at, format!("`{}` has no section §{section}", m.path));
            }
        }
        if let Some(anchor) = &m.anchor
            && !parsed.anchors.contains(anchor)
        {
            offence(m.at, format!("`{}` has no anchor #{anchor}", m.path));
        }
    }
    if file.extension().is_some_and(|e| e == "md") {
        let own = Parsed::from_text(text);
        for (at, _) in text.match_indices('§') {
            if cited.contains(&at) {
                continue;
            }
            if let Some((section, _)) = section_at(text, at)
                && !own.sections.contains(&section)
            {
                offence(at, format!("this file has no section §{section}"));
            }
        }
        for (at, _) in text.match_indices("](#") {
            let anchor: String = text[at + 3..]
                .chars()
                .take_while(|&c| is_word_char(c) || c == '-')
                .collect();
            if !own.anchors.contains(&anchor) {
                offence(at, format!("this file has no anchor #{anchor}"));
            }
        }
    }
    for (at, _) in text.match_indices(OUTSIDE) {
        offence(at, format!("`{OUTSIDE}` points outside the repository"));
    }
    for folder in OUTSIDE_FOLDERS {
        for (at, _) in text.match_indices(folder) {
            offence(at, format!("`{folder}` points outside the repository"));
        }
    }
}
