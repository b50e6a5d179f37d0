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
            l.split(',')
                .map(|f| f.trim_matches('"').to_string())
                .collect()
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
    // 28 cells are too many to draw: one curve per level of P(feedback), the
    // control (P(feedback) = 0) among them, 100 bins each.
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
        ["smear = 0", "smear = 0.2", "smear = 0.9"]
    );
    assert!(std::fs::read_to_string(out.join("heatmap.csv"))
        .unwrap()
        .starts_with("smear,p_feedback,"));
}
