//! `hfsweep plot`: every figure as a valid PNG and SVG, with CSV numbers
//! equal to the summary's.

use std::path::Path;

mod common;
use common::{hfsweep, results};

/// Equal to the last bits that JSON's decimal round trip keeps.
fn same(a: &str, b: &serde_json::Value) -> bool {
    let (a, b) = (a.parse::<f64>().unwrap(), b.as_f64().unwrap());
    (a - b).abs() <= 1e-15 * a.abs().max(1.0)
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            // Fields split at commas outside quotes ("[0.01, 0.03)" is one).
            let mut fields = vec![String::new()];
            let mut quoted = false;
            for ch in l.chars() {
                match ch {
                    '"' => quoted = !quoted,
                    ',' if !quoted => fields.push(String::new()),
                    c => fields.last_mut().unwrap().push(c),
                }
            }
            fields
        })
        .collect()
}

#[test]
fn plot_writes_valid_figures_whose_numbers_are_the_summarys() {
    let dir = results("sweeps/paper.toml", "plot-paper");
    let figures = dir.join("figures");
    hfsweep(&[
        "plot",
        dir.to_str().unwrap(),
        "--x",
        "p_feedback",
        "--y",
        "smear",
    ]);
    for name in ["figure2", "curves", "heatmap", "importance"] {
        let png = std::fs::read(figures.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png is not a PNG");
        let svg = std::fs::read_to_string(figures.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.contains("<svg") && svg.trim_end().ends_with("</svg>"),
            "{name}.svg"
        );
        assert!(figures.join(format!("{name}.csv")).exists());
    }
    // Figure 2's p_feedback panel is `summarize --by p_feedback`.
    let o = hfsweep(&[
        "summarize",
        dir.to_str().unwrap(),
        "--by",
        "p_feedback",
        "--format",
        "json",
    ]);
    let levels: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows: Vec<_> = csv(&figures.join("figure2.csv"))
        .into_iter()
        .filter(|r| r[0] == "p_feedback")
        .collect();
    assert_eq!(rows.len(), levels.as_array().unwrap().len());
    for (row, level) in rows.iter().zip(levels.as_array().unwrap()) {
        assert_eq!(row[1].parse::<f64>().ok(), level["p_feedback"].as_f64());
        assert_eq!(row[2].parse::<u64>().unwrap(), level["n"].as_u64().unwrap());
        assert!(
            same(&row[3], &level["mean_final_error"]) && same(&row[4], &level["sem"]),
            "{row:?} vs {level}"
        );
    }
    // The heatmap's cells are `summarize --by` over its two axes.
    let o = hfsweep(&[
        "summarize",
        dir.to_str().unwrap(),
        "--by",
        "p_feedback,smear",
        "--format",
        "json",
    ]);
    let levels: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let heat = csv(&figures.join("heatmap.csv"));
    assert_eq!(heat.len(), 9);
    for level in levels.as_array().unwrap() {
        let (x, y) = (level["p_feedback"].as_f64(), level["smear"].as_f64());
        let row = heat
            .iter()
            .find(|r| r[0].parse::<f64>().ok() == x && r[1].parse::<f64>().ok() == y)
            .expect("a heatmap cell per level");
        assert!(
            same(&row[3], &level["mean_final_error"]),
            "{row:?} vs {level}"
        );
    }
    // The importance bars are `summarize --importance`'s shares, every one.
    let o = hfsweep(&[
        "summarize",
        dir.to_str().unwrap(),
        "--importance",
        "--format",
        "json",
    ]);
    let shares: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let bars = csv(&figures.join("importance.csv"));
    assert_eq!(bars.len(), shares.as_array().unwrap().len());
    for share in shares.as_array().unwrap() {
        let bar = bars
            .iter()
            .find(|r| r[0] == share["group"] && r[1] == share["effect"])
            .expect("a bar per share");
        assert!(same(&bar[4], &share["share"]), "{bar:?} vs {share}");
    }
    // 28 cells are too many to draw: one curve per level of P(feedback) and
    // one for the control group, 100 bins each.
    let curves = csv(&figures.join("curves.csv"));
    assert_eq!(curves.len(), 4 * 100);
    assert!(
        curves.iter().all(|r| r[2] == "63" || r[2] == "60"),
        "trials per level and bin"
    );
    // Figure 2 has its three panels.
    let panels: std::collections::BTreeSet<String> = csv(&figures.join("figure2.csv"))
        .into_iter()
        .map(|r| r[0].clone())
        .collect();
    assert_eq!(panels.len(), 3);
}

#[test]
fn curves_can_be_drawn_per_level_of_a_key() {
    let dir = results("sweeps/smoke.toml", "plot-by");
    let out = dir.join("by-smear");
    hfsweep(&[
        "plot",
        dir.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--by",
        "smear",
        "--x",
        "smear",
        "--y",
        "p_feedback",
    ]);
    let series: std::collections::BTreeSet<String> = csv(&out.join("curves.csv"))
        .into_iter()
        .map(|r| r[0].clone())
        .collect();
    assert_eq!(
        series.into_iter().collect::<Vec<_>>(),
        ["control", "smear = 0.2", "smear = 0.9"]
    );
    assert!(std::fs::read_to_string(out.join("heatmap.csv"))
        .unwrap()
        .starts_with("smear,p_feedback,"));
}

/// A sweep run in its own scratch directory, and plotted.
fn sweep_results(name: &str, toml: &str) -> std::path::PathBuf {
    let out = common::run_text(&common::scratch(name), "results", toml);
    hfsweep(&["plot", out.to_str().unwrap()]);
    out.join("figures")
}

fn series(figures: &Path) -> std::collections::BTreeSet<String> {
    csv(&figures.join("curves.csv"))
        .into_iter()
        .map(|r| r[0].clone())
        .collect()
}

#[test]
fn a_random_groups_keys_are_binned_and_a_loguniform_one_drawn_on_a_log_axis() {
    let figures = sweep_results(
        "plot-random",
        r#"
name = "random"
seed = 11
steps = 300
fail_above = 10
bin_steps = 50
[[group]]
name = "explore"
method = "random"
samples = 60
p_feedback = { dist = "loguniform", low = 0.001, high = 0.3 }
smear = { dist = "uniform", low = 0.0, high = 0.95 }
[[group]]
name = "control"
control = true
replicates = 8
p_feedback = 0.0
"#,
    );
    // Figure 2: eight quantile bins per key, each at the mean of its cells'
    // values, inside its bin, all 60 samples among them.
    let rows = csv(&figures.join("figure2.csv"));
    for key in ["p_feedback", "smear"] {
        let bins: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == key).collect();
        assert_eq!(bins.len(), 8, "{key}: {bins:?}");
        let n: u64 = bins.iter().map(|b| b[2].parse::<u64>().unwrap()).sum();
        assert_eq!(n, 60, "{key}");
        for b in bins {
            let x: f64 = b[1].parse().unwrap();
            let (lo, hi) = b[7][1..b[7].len() - 1].split_once(", ").unwrap();
            let (lo, hi): (f64, f64) = (lo.parse().unwrap(), hi.parse().unwrap());
            // The edges are rounded for reading: within a digit of them.
            assert!(
                x >= lo * 0.9 && x <= hi * 1.1,
                "{key}: {x} outside {}",
                b[7]
            );
        }
    }
    let svg = std::fs::read_to_string(figures.join("figure2.svg")).unwrap();
    assert_eq!(
        svg.matches("(log scale)").count(),
        1,
        "p_feedback alone is loguniform"
    );
    assert!(svg.contains("P(feedback), per step (log scale)"));
    // The curves: the bins of the first key, and the control group.
    let names = series(&figures);
    assert_eq!(names.len(), 9, "{names:?}");
    assert!(
        names.contains("control") && names.iter().any(|n| n.starts_with("p_feedback ∈ [0.001")),
        "{names:?}"
    );
    // The heatmap: at most 8 × 8 bins, every sample in one.
    let heat = csv(&figures.join("heatmap.csv"));
    let n: u64 = heat.iter().map(|r| r[2].parse::<u64>().unwrap()).sum();
    assert!(heat.len() <= 64 && n == 60, "{heat:?}");
    assert!(heat[0][0].starts_with("[0.001, "), "{heat:?}");
}

#[test]
fn a_16_by_16_grid_keeps_its_levels_and_draws_at_most_ten_curves() {
    let figures = sweep_results(
        "plot-grid16",
        r#"
name = "grid16"
seed = 12
steps = 300
fail_above = 10
bin_steps = 50
[[group]]
name = "feedback"
p_feedback = { start = 0.01, stop = 0.16, num = 16 }
smear = { start = 0.0, stop = 0.9, num = 16 }
[[group]]
name = "control"
replicates = 8
p_feedback = 0.0
"#,
    );
    let rows = csv(&figures.join("figure2.csv"));
    for key in ["p_feedback", "smear"] {
        let levels: Vec<&Vec<String>> = rows.iter().filter(|r| r[0] == key).collect();
        assert_eq!(levels.len(), 16, "{key}");
        assert!(
            levels.iter().all(|r| r[7].is_empty() && r[2] == "16"),
            "{key}: levels, not bins"
        );
    }
    let svg = std::fs::read_to_string(figures.join("figure2.svg")).unwrap();
    assert!(!svg.contains("log scale"), "0.01 … 0.16 is an even grid");
    // 256 cells: the curves bin p_feedback's 16 levels in 8, with the control.
    let names = series(&figures);
    assert!(names.len() <= 10 && names.contains("control"), "{names:?}");
    assert!(names.contains("p_feedback ∈ [0.01, 0.03)"), "{names:?}");
    // The heatmap: every cell, its levels in their shortest form, a colour bar.
    let heat = csv(&figures.join("heatmap.csv"));
    assert_eq!(heat.len(), 256);
    let svg = std::fs::read_to_string(figures.join("heatmap.svg")).unwrap();
    let texts: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim()))
        .collect();
    for label in ["0.07", "0.84", "rad"] {
        assert!(
            texts.contains(&label),
            "heatmap.svg has no {label}: {texts:?}"
        );
    }
    assert!(!svg.contains("0.0699999"), "levels are shown short");
}

#[test]
fn each_figure_draws_only_the_groups_that_sweep_its_keys() {
    let out = common::run_text(
        &common::scratch("plot-groups"),
        "results",
        r#"
name = "groups"
seed = 13
steps = 300
fail_above = 10
bin_steps = 50
[base]
p_feedback = 0.2
[[group]]
name = "reward"
feedback_model = "reward"
replicates = 3
p_correct = [0.6, 0.9]
smear = [0.2, 0.5]
[[group]]
name = "coach"
feedback_model = "coach"
replicates = 2
p_correct = [0.6, 0.9]
[[group]]
name = "tamer"
feedback_model = "tamer"
replicates = 2
p_correct = [0.6, 0.9]
smear = [0.2, 0.5]
[[group]]
name = "scaled"
replicates = 2
feedback_scale = [0.5, 2.0]
[[group]]
name = "control"
control = true
replicates = 4
p_feedback = 0.0
"#,
    );
    let o = hfsweep(&["plot", out.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    // Figure 2: reward's cells only (6 trials a level), COACH left out and said.
    assert!(
        stderr.contains(
            "figure2 draws the groups of rule reward (`reward`) and leaves out `coach` (coach)"
        ),
        "{stderr}"
    );
    let figures = out.join("figures");
    let rows = csv(&figures.join("figure2.csv"));
    assert_eq!(rows.len(), 4, "{rows:?}");
    assert!(rows.iter().all(|r| r[2] == "6"), "{rows:?}");
    // A tick at each level, labelled as the level.
    let svg = std::fs::read_to_string(figures.join("figure2.svg")).unwrap();
    let texts: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim()))
        .collect();
    for label in ["0.6", "0.9", "0.2", "0.5"] {
        assert!(texts.contains(&label), "{label}: {texts:?}");
    }
    assert!(
        svg.contains("by feedback parameter, reward ("),
        "the title names it"
    );
    // The heatmap: reward's own two keys, its cells alone; TAMER sweeps
    // them too, at another rule, and is left out and said.
    assert!(
        stderr.contains("the heatmap draws the groups of rule reward (`reward`) and leaves out `tamer`, of another rule"),
        "{stderr}"
    );
    let heat = csv(&figures.join("heatmap.csv"));
    assert_eq!(heat.len(), 4, "{heat:?}");
    assert!(heat.iter().all(|r| r[2] == "3"), "{heat:?}");
    let svg = std::fs::read_to_string(figures.join("heatmap.svg")).unwrap();
    assert!(
        svg.contains("p_correct × smear, reward ("),
        "the title names it"
    );
}
