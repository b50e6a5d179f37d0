//! `hfsweep report` writes one self-contained HTML page that a headless
//! browser renders with every figure; `examples/curves.py` redraws the
//! curves from the same results. Without Chromium the browser check skips
//! loudly, unless HFSWEEP_REQUIRE_BROWSER=1 (CI), where it fails.

use std::path::Path;
use std::process::Command;

mod common;
use common::{hfsweep, results};

#[test]
fn the_report_is_one_page_with_its_figures_and_tables() {
    let dir = results("sweeps/paper.toml", "report-paper");
    hfsweep(&["report", dir.to_str().unwrap()]);
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>") && page.trim_end().ends_with("</html>"));
    // Figure 2, the curves, the heatmap, the importance of each key and
    // the study figure.
    assert_eq!(page.matches("<figure").count(), 5);
    assert!(
        !page.contains("src=\"http") && !page.contains("href=\"http"),
        "the page needs the network"
    );
    // The explorer's cells are the summary's, at full precision.
    let data = explorer_data(&page);
    let o = hfsweep(&["summarize", dir.to_str().unwrap(), "--format", "json"]);
    let rows: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
    let cells = data["cells"].as_array().unwrap();
    assert_eq!(cells.len(), rows.len());
    for (cell, row) in cells.iter().zip(&rows) {
        assert_eq!(cell["mean"], row["mean_final_error"], "{cell} vs {row}");
        assert_eq!(cell["n"], row["n"]);
        assert_eq!(cell["p"], row.get("p_holm").cloned().unwrap_or_default());
    }
    // Every trial's curve, on one grid of points.
    let points = data["curves"]["steps"].as_array().unwrap().len();
    let trials = data["trials"]["id"].as_array().unwrap().len();
    assert_eq!(trials, 249);
    let curves = embedded(&page, "hfsweep-curves");
    assert_eq!(curves.as_array().unwrap().len(), trials * points);
    assert!(
        page.contains("name = \"paper\""),
        "the sweep file is on the page"
    );
    // The paper's seven claims, each with a verdict.
    let claims = &page[page.find("Against the paper").expect("the paper's claims")
        ..page.find("<h2>Figures").unwrap()];
    assert_eq!(claims.matches("class=\"verdict\"").count(), 7, "{claims}");

    let Some(chromium) = chromium() else {
        return;
    };
    // Brushing P(feedback) over [0.03, 0.05] through the page's script
    // selects the cells `summarize` has there.
    let (lo, hi) = (0.03, 0.05);
    let inside: Vec<&serde_json::Value> = rows
        .iter()
        .filter(|r| {
            r["p_feedback"]
                .as_f64()
                .is_some_and(|p| (lo..=hi).contains(&p))
        })
        .collect();
    let n: u64 = inside.iter().map(|r| r["n"].as_u64().unwrap()).sum();
    assert_eq!((inside.len(), n), (18, 126));
    let dom = render(
        chromium,
        &dir.join("report.html"),
        &format!("#brush=p_feedback:{lo}:{hi}"),
    );
    assert!(
        dom.contains("data-figures-rendered=\"5\""),
        "not every figure rendered: {}",
        &dom[..dom.len().min(400)]
    );
    assert!(
        dom.contains(&format!("data-selected-cells=\"{}\"", inside.len())),
        "{}",
        &dom[..dom.len().min(600)]
    );
    assert!(dom.contains(&format!("data-selected-trials=\"{n}\"")));
    assert!(dom.contains("18 of 28 cells selected (126 finished trials)"));
    assert!(
        dom.contains("data-render-ms=\""),
        "the page says when it rendered"
    );
    // The table shows the selection's first page: 18 rows and a header.
    let table = &dom[dom.find("<table id=\"cells\"").unwrap()..];
    let table = &table[..table.find("</table>").unwrap()];
    assert_eq!(table.matches("<tr class=\"row").count(), 18, "{table}");
}

/// The JSON the page embeds for its explorer.
fn explorer_data(page: &str) -> serde_json::Value {
    embedded(page, "hfsweep-data")
}

/// The JSON of the page's script element `id`.
fn embedded(page: &str, id: &str) -> serde_json::Value {
    let start = format!("<script type=\"application/json\" id=\"{id}\">");
    let json = &page[page.find(&start).expect("the explorer's data") + start.len()..];
    let json = &json[..json.find("</script>").unwrap()];
    serde_json::from_str(&json.replace("<\\/", "</")).unwrap()
}

/// Chromium, or `None` (the browser checks skip loudly, except in CI).
fn chromium() -> Option<&'static str> {
    let found = common::browser::chromium();
    if found.is_none() {
        if std::env::var("HFSWEEP_REQUIRE_BROWSER").is_ok_and(|v| v == "1") {
            panic!("HFSWEEP_REQUIRE_BROWSER=1 but no Chromium: apt-get install chromium");
        }
        eprintln!("SKIPPED: no Chromium to render the report (apt-get install chromium)");
    }
    found
}

/// The page's DOM once headless Chromium has run its scripts.
fn render(chromium: &str, page: &Path, fragment: &str) -> String {
    // A profile of each page's own: tests render side by side, and two
    // Chromiums on one profile refuse each other.
    let results = page.parent().and_then(|d| d.file_name()).unwrap();
    let profile = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("chromium-profile")
        .join(results);
    common::browser::dom(chromium, page, fragment, &profile)
}

#[test]
fn the_python_example_redraws_the_curves() {
    let dir = results("sweeps/smoke.toml", "report-example");
    let png = dir.join("example-curves.png");
    let o = Command::new("python3")
        .args([
            "examples/curves.py",
            dir.to_str().unwrap(),
            png.to_str().unwrap(),
            "--by",
            "smear",
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("3 curves"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
}

#[test]
fn the_papers_claims_appear_only_where_they_apply() {
    // The smoke sweep varies the paper's factors, over 400 steps.
    let dir = results("sweeps/smoke.toml", "report-smoke");
    hfsweep(&["report", dir.to_str().unwrap()]);
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let section = &page[page.find("Against the paper").unwrap()..page.find("<h2>Figures").unwrap()];
    assert!(!section.contains("class=\"verdict\""), "{section}");
    // It varies P(correct) in no feedback cell (its control group's 1 aside).
    assert!(
        section.contains("Not compared: no group varies the paper")
            && section.contains("`feedback` does not vary the paper")
            && section.contains("s p_correct, smear over enough levels"),
        "{section}"
    );
    assert!(
        page.contains("compared with the control group, the cells without feedback"),
        "cells paragraph"
    );
}

/// The body's `data-NAME` attribute, unescaped.
fn attribute(dom: &str, name: &str) -> String {
    let start = format!("data-{name}=\"");
    let at = dom.find(&start).unwrap_or_else(|| panic!("no data-{name}")) + start.len();
    dom[at..at + dom[at..].find('"').unwrap()]
        .replace("&quot;", "\"")
        .replace("&amp;", "&")
}

/// The smoke sweep's report, its page, its explorer's data and Chromium:
/// the smoke sweep varies P(correct) in its control cell alone, and its
/// control's P(feedback) is 0.
fn smoke_report(
    name: &str,
) -> Option<(std::path::PathBuf, String, serde_json::Value, &'static str)> {
    let dir = results("sweeps/smoke.toml", name);
    hfsweep(&["report", dir.to_str().unwrap()]);
    let chromium = chromium()?;
    let page = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let data = explorer_data(&page);
    Some((dir.join("report.html"), page, data, chromium))
}

/// The explorer's axes as it drew them: name, tick labels, cells outside.
fn axes(chromium: &str, page: &Path) -> Vec<serde_json::Value> {
    serde_json::from_str(&attribute(&render(chromium, page, ""), "axes")).unwrap()
}

#[test]
fn the_explorer_draws_the_control_within_its_axes() {
    let Some((page, _, _, chromium)) = smoke_report("report-axes-control") else {
        return;
    };
    for axis in axes(chromium, &page) {
        assert_eq!(axis["outside"], 0, "{axis}");
    }
}

#[test]
fn the_explorer_ticks_an_axis_within_its_values() {
    let Some((page, _, data, chromium)) = smoke_report("report-axes-ticks") else {
        return;
    };
    for (k, axis) in axes(chromium, &page).iter().enumerate() {
        let Some(key) = data["keys"].get(k).filter(|key| key["numeric"] == true) else {
            continue;
        };
        let values: Vec<f64> = data["cells"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["v"][k].as_f64().unwrap())
            .collect();
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        for tick in axis["ticks"].as_array().unwrap() {
            let t: f64 = tick.as_str().unwrap().parse().unwrap();
            assert!(
                t >= lo - 1e-9 && t <= hi + 1e-9,
                "{}: tick {t} outside [{lo}, {hi}]",
                key["name"]
            );
        }
    }
}

#[test]
fn the_explorer_clips_trial_curves_to_the_means() {
    let Some((page_path, page, data, chromium)) = smoke_report("report-axes-curves") else {
        return;
    };
    // A picked cell's trial curves do not stretch the error axis: it spans
    // the means ± SEM, below the largest single trial's error.
    let cells = data["cells"].as_array().unwrap();
    let unit = data["curves"]["unit"].as_f64().unwrap();
    let points = data["curves"]["steps"].as_array().unwrap().len();
    let curves = embedded(&page, "hfsweep-curves");
    let curves = curves.as_array().unwrap();
    let (pick, cell) = cells
        .iter()
        .enumerate()
        .max_by_key(|(_, c)| c["trials"].as_u64())
        .unwrap();
    let first = cell["first"].as_u64().unwrap() as usize;
    let trials = cell["trials"].as_u64().unwrap() as usize;
    let highest = curves[first * points..(first + trials) * points]
        .iter()
        .filter_map(|v| v.as_f64())
        .fold(0.0f64, f64::max)
        * unit;
    let dom = render(chromium, &page_path, &format!("#pick={pick}"));
    let range = attribute(&dom, "curves-range");
    let hi: f64 = range.split(' ').nth(1).unwrap().parse().unwrap();
    assert!(
        hi < highest,
        "the axis reaches {hi}, the highest trial {highest}"
    );
    assert!(dom.contains("<h3>Trials of"), "the cell was picked");
}
