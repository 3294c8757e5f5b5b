//! Docs that cannot rot (issue 29): every flag README.md and docs/*.md give a bench binary is
//! one its `--help` lists, docs/cli.md's reference is `hil --help` as the binary prints it, and
//! every block marked `<!-- doc-test -->` runs, as written, in a scratch folder.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use hil_tests::{bin, scratch_dir};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// README.md and docs/*.md, with their text.
fn documents() -> Vec<(PathBuf, String)> {
    let mut paths = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    paths.extend(docs);
    paths
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect()
}

/// A fenced block: the line before its opening fence, its info string, its text.
struct Block {
    marker: String,
    info: String,
    text: String,
}

fn blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut lines = text.lines();
    let mut before = "";
    while let Some(line) = lines.next() {
        let Some(info) = line.trim_start().strip_prefix("```") else {
            before = line;
            continue;
        };
        // A block in a list item is indented like its fence.
        let indent = line.len() - line.trim_start().len();
        let mut body = String::new();
        for l in lines.by_ref() {
            if l.trim_start().starts_with("```") {
                break;
            }
            let cut = l.len() - l.trim_start().len();
            body.push_str(&l[cut.min(indent)..]);
            body.push('\n');
        }
        out.push(Block {
            marker: before.trim().to_owned(),
            info: info.trim().to_owned(),
            text: body,
        });
        before = "";
    }
    out
}

/// The inline code spans of `text` outside fenced blocks.
fn inline_spans(text: &str) -> Vec<String> {
    let mut prose = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    prose
        .split('`')
        .skip(1)
        .step_by(2)
        .map(|s| s.replace("\\|", "|"))
        .collect()
}

/// Shell-like words of one command line: (word, was quoted). Backslash-newlines join lines.
fn words(line: &str) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    let mut chars = line.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
            continue;
        }
        let mut word = String::new();
        let mut quoted = false;
        while let Some(&c) = chars.peek() {
            match c {
                '\'' | '"' => {
                    quoted = true;
                    chars.next();
                    for q in chars.by_ref() {
                        if q == c {
                            break;
                        }
                        word.push(q);
                    }
                }
                c if c.is_whitespace() => break,
                c => {
                    word.push(c);
                    chars.next();
                }
            }
        }
        out.push((word, quoted));
    }
    out
}

/// The flags each `--help` lists, by command (`hil run`, `plant-sim`...).
struct Help {
    flags: BTreeMap<String, Vec<String>>,
    subcommands: BTreeMap<String, Vec<String>>,
}

fn help_of(command: &[&str]) -> String {
    let out = Command::new(bin(command[0]))
        .args(&command[1..])
        .arg("--help")
        .output()
        .unwrap();
    assert!(out.status.success(), "{command:?} --help: {out:?}");
    String::from_utf8(out.stdout).unwrap()
}

fn parse_help(text: &str) -> (Vec<String>, Vec<String>) {
    let mut flags = vec!["--help".to_owned()];
    let mut subcommands = Vec::new();
    let mut in_commands = false;
    for line in text.lines() {
        if line.starts_with("Commands:") {
            in_commands = true;
            continue;
        }
        if !line.starts_with(' ') {
            in_commands = false;
        }
        let t = line.trim_start();
        let flag = t.strip_prefix("-").filter(|_| line.starts_with("  "));
        if let Some(rest) = flag {
            let rest = rest.trim_start_matches(|c: char| c.is_alphanumeric() || c == ',');
            let rest = rest.trim_start();
            if let Some(long) = rest.strip_prefix("--").or_else(|| t.strip_prefix("--")) {
                let name: String = long
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '-')
                    .collect();
                flags.push(format!("--{name}"));
            }
        } else if in_commands && line.starts_with("  ") && !line.starts_with("      ") {
            if let Some(name) = t.split_whitespace().next().filter(|n| *n != "help") {
                subcommands.push(name.to_owned());
            }
        }
    }
    (flags, subcommands)
}

impl Help {
    fn load() -> Self {
        let mut help = Help {
            flags: BTreeMap::new(),
            subcommands: BTreeMap::new(),
        };
        let mut queue: Vec<Vec<String>> = ["hil", "plant-sim", "controller"]
            .iter()
            .map(|b| vec![(*b).to_owned()])
            .collect();
        while let Some(command) = queue.pop() {
            let args: Vec<&str> = command.iter().map(String::as_str).collect();
            let (flags, subs) = parse_help(&help_of(&args));
            for s in &subs {
                let mut next = command.clone();
                next.push(s.clone());
                queue.push(next);
            }
            help.flags.insert(command.join(" "), flags);
            help.subcommands.insert(command.join(" "), subs);
        }
        help
    }

    /// The problems of one command line's uses of the bench's binaries.
    fn check_line(&self, line: &str) -> Vec<String> {
        let words = words(line);
        let mut problems = Vec::new();
        let mut i = 0;
        while i < words.len() {
            let (w, quoted) = &words[i];
            let name = w.rsplit('/').next().unwrap_or_default();
            i += 1;
            if *quoted || !self.flags.contains_key(name) {
                continue;
            }
            let mut command = name.to_owned();
            while let Some((next, _)) = words.get(i) {
                let subs = &self.subcommands[&command];
                match subs.iter().find(|s| *s == next.trim_matches(['[', ']'])) {
                    Some(s) => {
                        command = format!("{command} {s}");
                        i += 1;
                    }
                    None => break,
                }
            }
            // The flags up to the end of this command.
            while let Some((word, quoted)) = words.get(i) {
                if ["|", ";", "&&", "||", "#", ">", "2>&1"].contains(&word.as_str()) {
                    break;
                }
                i += 1;
                let bare = word.trim_start_matches('[');
                if *quoted || !bare.starts_with("--") {
                    continue;
                }
                let flag: String = bare
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '-')
                    .collect();
                if flag.len() > 2 && !self.flags[&command].contains(&flag) {
                    problems.push(format!("`{command}` has no {flag}"));
                }
            }
        }
        problems
    }
}

/// One logical command line per line of `text`, backslash continuations joined.
fn command_lines(text: &str) -> Vec<String> {
    text.replace("\\\n", " ")
        .lines()
        .map(|l| l.trim_start_matches("$ ").to_owned())
        .collect()
}

#[test]
fn every_flag_the_docs_give_a_bench_binary_is_one_it_takes() {
    let help = Help::load();
    assert!(help.flags["hil run"].contains(&"--lockstep".to_owned()));
    let mut problems = Vec::new();
    for (path, text) in documents() {
        let shell = blocks(&text)
            .into_iter()
            .filter(|b| matches!(b.info.as_str(), "sh" | "bash" | "console" | "shell" | ""))
            .flat_map(|b| command_lines(&b.text));
        for line in shell.chain(inline_spans(&text)) {
            for p in help.check_line(&line) {
                problems.push(format!("{}: {p} (in `{}`)", path.display(), line.trim()));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn a_renamed_flag_is_caught() {
    let help = Help::load();
    let said = help.check_line("target/release/hil run pendulum --lock-step --out x");
    assert_eq!(said, vec!["`hil run` has no --lock-step"]);
    let fine = help.check_line("hil fmu build && hil run pendulum --controller-cmd 'x --nope'");
    assert!(fine.is_empty(), "{fine:?}");
}

/// docs/cli.md's generated reference: each command's `--help`, between these markers.
const BEGIN: &str =
    "<!-- generated by tests/tests/docs.rs from --help: UPDATE_DOCS=1 rewrites it -->";
const END: &str = "<!-- end of the generated reference -->";

fn reference(help: &Help) -> String {
    let mut out = format!("{BEGIN}\n");
    for command in help.flags.keys() {
        let args: Vec<&str> = command.split(' ').collect();
        let text = help_of(&args);
        out.push_str(&format!("\n### `{command}`\n\n```text\n{}```\n", text));
    }
    out.push_str(&format!("\n{END}\n"));
    out
}

#[test]
fn docs_cli_md_carries_every_commands_help_as_the_binaries_print_it() {
    let help = Help::load();
    let path = root().join("docs/cli.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let generated = reference(&help);
    let current = match (text.find(BEGIN), text.find(END)) {
        (Some(a), Some(b)) => &text[a..b + END.len() + 1],
        _ => "",
    };
    if std::env::var_os("UPDATE_DOCS").is_some() {
        let updated = match current.is_empty() {
            true => format!("{text}\n## Reference\n\n{generated}"),
            false => text.replace(current, &generated),
        };
        std::fs::write(&path, updated).unwrap();
        return;
    }
    assert!(
        current == generated,
        "docs/cli.md's reference differs from the binaries' --help: run \
         `UPDATE_DOCS=1 cargo nextest run --release -E 'binary(docs)'` and commit it"
    );
}

/// The scratch folder a marked block runs in: the repository's entries linked in, `runs/` its
/// own.
fn stage(dir: &Path) {
    for entry in std::fs::read_dir(root()).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name();
        if name == "runs" || name == ".git" {
            continue;
        }
        std::os::unix::fs::symlink(entry.path(), dir.join(&name)).unwrap();
    }
}

#[test]
fn every_marked_block_runs_as_written() {
    let dir = scratch_dir("doc-blocks");
    stage(&dir);
    let profile = bin("hil").parent().unwrap().file_name().unwrap().to_owned();
    let mut ran = 0;
    for (path, text) in documents() {
        for block in blocks(&text) {
            let marker = block.marker.as_str();
            if let Some(file) = marker
                .strip_prefix("<!-- doc-test: file ")
                .and_then(|m| m.strip_suffix(" -->"))
            {
                std::fs::write(dir.join(file), &block.text).unwrap();
                continue;
            }
            if marker != "<!-- doc-test -->" {
                continue;
            }
            let script = block.text.replace(
                "target/release/",
                &format!("target/{}/", profile.to_string_lossy()),
            );
            let out = Command::new("bash")
                .args(["-euo", "pipefail", "-c", &script])
                .current_dir(&dir)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{}: this block failed ({:?}):\n{}\n{}{}",
                path.display(),
                out.status.code(),
                block.text,
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 3, "only {ran} marked blocks");
}
