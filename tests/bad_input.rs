//! Bad sweeps are refused before any work: the corpus in tests/bad/ (each
//! file states the words its message must contain), and random mutations of
//! the shipped sweep files, which must never make the program panic.

use hfsweep::sweep::Sweep;
use rand::{Rng, SeedableRng};
use std::collections::HashSet;
use std::path::Path;
use std::process::Command;

#[test]
fn every_bad_sweep_is_refused_with_its_own_message_and_no_output() {
    let mut files: Vec<_> = std::fs::read_dir("tests/bad")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 30, "only {} bad sweeps", files.len());
    let mut messages = HashSet::new();
    for file in &files {
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad-output");
        let _ = std::fs::remove_dir_all(&out);
        let o = Command::new(env!("CARGO_BIN_EXE_hfsweep"))
            .args(["run", file.to_str().unwrap(), "--backend", "cpu", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{}: {stderr}", file.display());
        assert!(
            stderr.contains(&*file.to_string_lossy()),
            "{}: the message names no file: {stderr}",
            file.display()
        );
        for line in std::fs::read_to_string(file).unwrap().lines() {
            if let Some(expect) = line.strip_prefix("# expect: ") {
                assert!(
                    stderr.contains(expect),
                    "{}: no {expect:?} in {stderr}",
                    file.display()
                );
            }
        }
        assert!(
            !out.exists(),
            "{}: a refused sweep wrote {}",
            file.display(),
            out.display()
        );
        let first = stderr
            .lines()
            .next()
            .unwrap_or("")
            .replace(&*file.to_string_lossy(), "");
        assert!(
            messages.insert(first.clone()),
            "{}: the same message as another file: {first}",
            file.display()
        );
    }
}

/// One random edit: delete a span, insert a token, or duplicate or drop a line.
fn mutate(text: &str, rng: &mut impl Rng) -> String {
    const TOKENS: &[&str] = &[
        "=",
        "[",
        "]",
        "{",
        "}",
        "\"",
        "'",
        ",",
        ".",
        "0",
        "-1",
        "1e309",
        "nan",
        "inf",
        "-0.0",
        "4294967296",
        "\n",
        "\n[[group]]\n",
        "\n[base]\n",
        "p_feedback",
        "smear",
        "num",
        "start",
        "stop",
        "dist",
        "samples",
        "method = 'random'",
        "replicates = ",
        "0.5",
        "#",
        "é",
        "\t",
        "tile_resolutions = [[",
        "tilings = ",
    ];
    let mut s: Vec<char> = text.chars().collect();
    match rng.random_range(0..4) {
        0 if !s.is_empty() => {
            let a = rng.random_range(0..s.len());
            let b = (a + rng.random_range(1..8)).min(s.len());
            s.drain(a..b);
        }
        1 => {
            let at = rng.random_range(0..=s.len());
            let t = TOKENS[rng.random_range(0..TOKENS.len())];
            s.splice(at..at, t.chars());
        }
        _ => {
            let mut lines: Vec<String> = s
                .iter()
                .collect::<String>()
                .lines()
                .map(String::from)
                .collect();
            if !lines.is_empty() {
                let i = rng.random_range(0..lines.len());
                if rng.random_bool(0.5) {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                } else {
                    lines.remove(i);
                }
            }
            return lines.join("\n");
        }
    }
    s.into_iter().collect()
}

#[test]
fn random_mutations_of_valid_sweeps_never_panic() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2017);
    let sources: Vec<String> = [
        "sweeps/smoke.toml",
        "sweeps/paper.toml",
        "tests/resume.toml",
    ]
    .iter()
    .map(|p| std::fs::read_to_string(p).unwrap())
    .collect();
    let (mut refused, mut accepted) = (0, 0);
    for i in 0..3000 {
        let mut text = sources[i % sources.len()].clone();
        for _ in 0..rng.random_range(1..4) {
            text = mutate(&text, &mut rng);
        }
        let result =
            std::panic::catch_unwind(|| Sweep::parse(&text, "mutant.toml").map(|s| s.trials.len()));
        match result {
            Err(_) => panic!("Sweep::parse panicked on:\n{text}"),
            Ok(Ok(_)) => accepted += 1,
            Ok(Err(e)) => {
                assert!(
                    e.to_string().starts_with("mutant.toml"),
                    "a message that names no file: {e}"
                );
                refused += 1;
            }
        }
    }
    eprintln!("{refused} mutants refused, {accepted} accepted");
    assert!(
        refused > 500 && accepted > 100,
        "{refused} refused, {accepted} accepted"
    );
}
