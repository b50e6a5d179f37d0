//! `person.toml`: a sweep centred on a fit. Each person is a random group
//! over the intervals of the parameters its chosen model has and its log
//! identifies, every sample crossed with the three rules; beside it, the
//! paper's control, with no feedback.

use super::Fitted;
use crate::model::params::{self, Kind, MAX_LATENESS};
use crate::model::rules::NAMES;
use std::fmt::Write;

/// Samples each person's group draws, and their replicates.
pub const SAMPLES: u32 = 32;
pub const REPLICATES: u32 = 2;

/// The name of the sweep around the person of the log at `log`: the log's
/// directory's name in the characters a sweep name allows, and `-person`,
/// so that its results go to a directory of their own.
pub fn name_of(log: &std::path::Path) -> String {
    let dir = log
        .canonicalize()
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_default();
    let kept: String = dir
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_".contains(c) {
                c
            } else {
                '-'
            }
        })
        .take(40)
        .collect();
    match kept.trim_matches('-') {
        "" => "person".into(),
        k => format!("{k}-person"),
    }
}

/// The sweep file's text, named `name`, of `steps` steps a trial.
pub fn sweep_text(name: &str, fitted: &[Fitted], steps: u32, seed: u64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# A sweep around the trainers `hfsweep fit` found: each person's"
    );
    let _ = writeln!(
        s,
        "# parameters drawn over their 95 % intervals, crossed with the three"
    );
    let _ = writeln!(
        s,
        "# feedback-use rules, beside the paper's control (docs/PEOPLE.md)."
    );
    let _ = writeln!(s, "name = {}", toml::Value::from(name));
    let _ = writeln!(s, "seed = {seed}");
    let _ = writeln!(s, "steps = {steps}");
    for (i, f) in fitted.iter().enumerate() {
        let group = match f.cell {
            Some(c) => format!("person-{c:016x}"),
            None if fitted.len() == 1 => "person".to_string(),
            None => format!("person-{}", i + 1),
        };
        let _ = writeln!(s, "\n[[group]]\nname = \"{group}\"\nmethod = \"random\"\nsamples = {SAMPLES}\nreplicates = {REPLICATES}");
        for line in lines(f) {
            let _ = writeln!(s, "{line}");
        }
        let rules: Vec<String> = NAMES.iter().map(|n| format!("\"{n}\"")).collect();
        let _ = writeln!(s, "[group.cross]\nfeedback_model = [{}]", rules.join(", "));
    }
    let _ = writeln!(
        s,
        "\n[[group]]\nname = \"control\"\ncontrol = true\nreplicates = 20\np_feedback = 0.0"
    );
    s
}

/// One key per parameter of the chosen model that the log identifies: a
/// value where its interval is a point, else a uniform draw over it.
fn lines(f: &Fitted) -> Vec<String> {
    let interval = |name: &str| {
        f.around
            .iter()
            .find(|r| r.parameter == name && r.chosen)
            .and_then(|r| r.interval)
    };
    let mut out = Vec::new();
    let mut delay_hi = 0.0;
    for r in f.around.iter().filter(|r| r.chosen) {
        let Some([mut lo, mut hi]) = r.interval else {
            continue;
        };
        match r.parameter {
            // d + j ≤ 63 for every draw.
            "delay_jitter" => {
                let most = f64::from(MAX_LATENESS) - delay_hi;
                (lo, hi) = (lo.min(most), hi.min(most));
            }
            "feedback_delay" => delay_hi = hi,
            // A spell or half-life without end is a sweep file's 0; a
            // draw stays within a thousand times its interval's start.
            "attention_on" | "attention_off" | "feedback_half_life" if lo.is_infinite() => {
                continue;
            }
            "attention_on" | "attention_off" | "feedback_half_life" if hi.is_infinite() => {
                hi = lo * 1e3;
            }
            _ => {}
        }
        if r.parameter == "attention_off"
            && interval("attention_on").is_none_or(|i| i[0].is_infinite())
        {
            continue;
        }
        // Whole-step parameters are drawn as integers.
        let whole = params::spec(r.parameter).is_some_and(|(_, s)| s.kind == Kind::Int);
        if whole {
            (lo, hi) = (lo.round(), hi.round());
        }
        let value = |x: f64| {
            if whole {
                format!("{}", x as i64)
            } else {
                format!("{x:?}")
            }
        };
        out.push(if hi <= lo {
            format!("{} = {}", r.parameter, value(lo))
        } else {
            format!(
                "{} = {{ dist = \"uniform\", low = {}, high = {} }}",
                r.parameter,
                value(lo),
                value(hi)
            )
        });
    }
    // A spell's other half must be set wherever one is.
    if out.iter().any(|l| l.starts_with("attention_on"))
        && !out.iter().any(|l| l.starts_with("attention_off"))
    {
        out.push("attention_off = 1.0".into());
    }
    out
}
