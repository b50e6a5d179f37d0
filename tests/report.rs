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
    // Figure 2, the curves, the heatmap and the importance of each key.
    assert_eq!(page.matches("<figure").count(), 4);
    assert!(
        !page.contains("src=\"http") && !page.contains("href=\"http"),
        "the page needs the network"
    );
    // The summary's numbers are the page's, rounded for reading.
    let o = hfsweep(&["summarize", dir.to_str().unwrap(), "--format", "csv"]);
    let csv = String::from_utf8_lossy(&o.stdout);
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let column = header
        .iter()
        .position(|h| *h == "mean_final_error")
        .unwrap();
    for line in csv.lines().skip(1) {
        let mean: f64 = line.split(',').nth(column).unwrap().parse().unwrap();
        assert!(
            page.contains(&format!("<td>{mean:.4}</td>")),
            "{mean:.4} is not in the report"
        );
    }
    assert!(
        page.contains("name = \"paper\""),
        "the sweep file is on the page"
    );
    // The paper's seven claims, each with a verdict.
    let claims = &page[page.find("Against the paper").expect("the paper's claims")
        ..page.find("<h2>Figures").unwrap()];
    assert_eq!(claims.matches("class=\"verdict\"").count(), 7, "{claims}");

    let chromium = ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| {
            Command::new(c)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        });
    let Some(chromium) = chromium else {
        if std::env::var("HFSWEEP_REQUIRE_BROWSER").is_ok_and(|v| v == "1") {
            panic!("HFSWEEP_REQUIRE_BROWSER=1 but no Chromium: apt-get install chromium");
        }
        eprintln!("SKIPPED: no Chromium to render the report (apt-get install chromium)");
        return;
    };
    let profile = Path::new(env!("CARGO_TARGET_TMPDIR")).join("chromium-profile");
    let url = format!(
        "file://{}",
        std::fs::canonicalize(dir.join("report.html"))
            .unwrap()
            .display()
    );
    let o = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(["--dump-dom", &url])
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&o.stdout);
    assert!(
        dom.contains("data-figures-rendered=\"4\""),
        "not every figure rendered: {}",
        &dom[..dom.len().min(400)]
    );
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
    assert!(
        section.contains("Not compared: its trials run 400 steps, the paper&#39;s 10000")
            || section.contains("Not compared: its trials run 400 steps, the paper's 10000"),
        "{section}"
    );
    assert!(
        page.contains("compared with the control group, the cells without feedback"),
        "cells paragraph"
    );
}
