//! `hfsweep report`: one self-contained HTML page for a results directory,
//! that works offline: how the sweep ran, an explorer (a sortable, filtered
//! cell table, parallel coordinates whose axes brush, learning curves of the
//! cells selected), the figures (inline SVG), the tables per swept key, for
//! a sweep of the paper's factors the paper's claims with a verdict each,
//! the numbers as CSV and links to the Parquet parts.

mod claims;
mod explore;
mod verdict;

use crate::analysis::lineage::Population;
use crate::analysis::summary::{summarize, Failures, Options, Summary, Test, BINS};
use crate::output::{Dataset, CURVES};
use crate::plot::{self, Figure};
use crate::table::batch;
pub use claims::{claims_by, judged, paper_claims};
use std::collections::BTreeSet;
use std::fmt::Write;
use std::path::Path;
pub use verdict::{batch as claims_batch, text as claims_text};
pub use verdict::{Claim, Claims, NotCompared, Verdict};

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn table(summary: &Summary) -> String {
    let mut html = String::from("<table>\n");
    for (i, row) in summary.rows().iter().enumerate() {
        let tag = if i == 0 { "th" } else { "td" };
        html += "<tr>";
        for field in row {
            let _ = write!(html, "<{tag}>{}</{tag}>", escape(field));
        }
        html += "</tr>\n";
    }
    html + "</table>\n"
}

/// How the directory's runs went, from its manifests: trials, parts,
/// backends, hosts, engine versions, when, and compute time; and what its
/// reader should know about it.
fn run_info(data: &Dataset, summary: &Summary) -> String {
    let (mut backends, mut hosts, mut engines) =
        (BTreeSet::new(), BTreeSet::new(), BTreeSet::new());
    let (mut seconds, mut parts, mut first, mut last) = (0.0, 0, u64::MAX, 0);
    for p in data.parts() {
        backends.insert(p.backend.as_str());
        hosts.extend(p.host.split(", ").filter(|h| !h.is_empty()));
        engines.extend(p.engine.split(", ").filter(|e| !e.is_empty()));
        if p.written > 0 {
            first = first.min(p.written);
            last = last.max(p.written);
        }
        seconds += p.seconds;
        parts += 1;
    }
    let list = |set: BTreeSet<&str>| match set.is_empty() {
        true => "not recorded".to_string(),
        false => escape(&set.into_iter().collect::<Vec<_>>().join(", ")),
    };
    let when = match last {
        0 => "not recorded".to_string(),
        _ if utc(first) == utc(last) => utc(last),
        _ => format!("{} to {}", utc(first), utc(last)),
    };
    let mut h = format!(
        "<dl class=\"meta\"><dt>trials</dt><dd>{} in {parts} parts</dd><dt>backends</dt><dd>{}</dd>\
         <dt>compute</dt><dd>{seconds:.1} s (the batches' wall-clock time, summed)</dd>\
         <dt>run</dt><dd>{when}</dd><dt>hosts</dt><dd>{}</dd><dt>engine</dt><dd>{} (this report: hfsweep {}, {})</dd></dl>\n",
        data.trials(),
        list(backends),
        list(hosts),
        list(engines),
        env!("CARGO_PKG_VERSION"),
        utc(crate::output::manifest::now()),
    );
    for note in &summary.notes {
        let _ = writeln!(h, "<p class=\"note\">Note: {}</p>", escape(note));
    }
    h
}

/// Unix seconds as a UTC date and time, to the minute.
fn utc(secs: u64) -> String {
    let (days, rest) = ((secs / 86_400) as i64, secs % 86_400);
    // Howard Hinnant's days-to-civil algorithm.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02} {:02}:{:02} UTC",
        rest / 3600,
        rest % 3600 / 60
    )
}

/// The claims (rows) at each combination of levels of `keys` (columns): ✓ where one holds,
/// ✗ where not, with its statistic; hover for our numbers.
fn claims_matrix(levels: &[(Vec<String>, Claims)], keys: &[String]) -> String {
    let mut h = format!(
        "<h3>The claims by {}</h3>\n<table><tr><th>claim</th>",
        escape(&keys.join(", "))
    );
    for (level, _) in levels {
        let named: Vec<String> = keys
            .iter()
            .zip(level)
            .map(|(k, l)| format!("{k} = {l}"))
            .collect();
        let _ = write!(h, "<th>{}</th>", escape(&named.join(", ")));
    }
    h += "</tr>\n";
    // Every claim of any level, in the order they first appear.
    let mut names: Vec<&'static str> = Vec::new();
    for claim in levels.iter().filter_map(|(_, c)| c.as_ref().ok()).flatten() {
        if !names.contains(&claim.claim) {
            names.push(claim.claim);
        }
    }
    for name in names {
        let _ = write!(h, "<tr><td>{}</td>", escape(name));
        for (_, claims) in levels {
            match claims
                .as_ref()
                .map(|cs| cs.iter().find(|c| c.claim == name))
            {
                Ok(Some(c)) => {
                    let _ = write!(
                        h,
                        "<td class=\"verdict-by\" title=\"{}\">{} {}</td>",
                        escape(&c.ours).replace('"', "&quot;"),
                        if c.holds() { "✓" } else { "✗" },
                        verdict::statistic(c.statistic)
                    );
                }
                Ok(None) => h += "<td>—</td>",
                Err(why) => {
                    let _ = write!(
                        h,
                        "<td title=\"{}\">n/a</td>",
                        escape(&why.0).replace('"', "&quot;")
                    );
                }
            }
        }
        h += "</tr>\n";
    }
    h + "</table>\n"
}

/// A link that downloads `text` as `name`, from the page itself.
fn download(name: &str, text: &str) -> String {
    use base64::Engine;
    format!(
        "<a download=\"{name}\" href=\"data:text/csv;base64,{}\">{name}</a>",
        base64::engine::general_purpose::STANDARD.encode(text)
    )
}

/// Links to the Parquet parts: relative where the page sits in the results
/// directory, else by absolute path.
fn parts(data: &Dataset, page: &Path) -> String {
    let beside = page
        .parent()
        .and_then(|p| {
            std::fs::canonicalize(if p.as_os_str().is_empty() {
                Path::new(".")
            } else {
                p
            })
            .ok()
        })
        .zip(std::fs::canonicalize(&data.dir).ok())
        .is_some_and(|(p, d)| p == d);
    let base = match beside {
        true => String::new(),
        false => {
            let dir = std::fs::canonicalize(&data.dir).unwrap_or_else(|_| data.dir.clone());
            format!("file://{}/", dir.display())
        }
    };
    let mut h = String::new();
    // The feedback log's tables too, where trials recorded one.
    for table in crate::output::TABLES {
        let links: Vec<String> = data
            .parts()
            .filter(|p| p.tables().contains(&table))
            .map(|p| format!("<a href=\"{base}{table}/{0}\">{0}</a>", escape(&p.file)))
            .collect();
        if links.is_empty() {
            continue;
        }
        let _ = writeln!(
            h,
            "<details><summary>{table}/: {} Parquet parts</summary><p class=\"parts\">{}</p></details>",
            links.len(),
            links.join(" ")
        );
    }
    h
}

/// `hfsweep report`: the report of the results directory `dir`, written
/// at `out` (by default `dir/report.html`); `notes` hears the directory's
/// warnings once it is open. Returns the page's path.
pub fn write(
    dir: &Path,
    out: Option<&Path>,
    claims_by: &[String],
    options: Options,
    notes: impl FnOnce(&[String]),
) -> anyhow::Result<std::path::PathBuf> {
    let out = out.map_or_else(|| dir.join("report.html"), Path::to_path_buf);
    let data = Dataset::open(dir)?;
    notes(&data.warnings);
    crate::analysis::summary::named_once("--claims-by", claims_by)?;
    let page = html(&data, &out, claims_by, options)?;
    crate::output::write_file_atomic(&out, page.as_bytes())?;
    Ok(out)
}

/// The report's HTML, to be written at `page`. Its script marks on the body,
/// once it has rendered, how many figures did (`data-figures-rendered`),
/// how long the explorer took (`data-render-ms`) and what it selects
/// (`data-selected-cells`, `data-selected-trials`), for headless checks.
/// With `claims_by`, the claims at each combination of levels of those keys
/// too; `options` say what a diverged trial counts as and which tests run.
pub fn html(
    data: &Dataset,
    page: &Path,
    claims_by: &[String],
    options: Options,
) -> anyhow::Result<String> {
    let summary = summarize(data, options)?;
    let name = &data.sweep.name;
    // The curves table, read once: for the explorer, then the figures.
    let curves = data.read(CURVES)?;
    // The explorer and the figures leave diverged trials out, whatever the
    // tables count them as (a mean of +∞ has no place on an axis).
    let drawn = match options.failures {
        Failures::Exclude => None,
        _ => Some(summarize(
            data,
            Options {
                failures: Failures::Exclude,
                ..options
            },
        )?),
    };
    let drawn = drawn.as_ref().unwrap_or(&summary);
    let (json, explored) = explore::data(data, drawn, &curves)?;
    let request = plot::Request {
        compare: true,
        versus: drawn_versus(drawn),
        ..Default::default()
    };
    let mut figures: Vec<Box<dyn Figure>> = plot::figures(curves, drawn, &request)?.figures;
    // The trained populations, read once: for their section and figure.
    let trained = crate::analysis::lineage::populations(data);
    figures.extend(
        plot::schedules(&trained, data.sweep.steps).map(|s| Box::new(s) as Box<dyn Figure>),
    );
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>hfsweep: {}</title>\n<style>{}</style></head>\n\
         <body data-figures=\"{}\">\n<h1>Sweep <code>{}</code></h1>\n",
        escape(name),
        include_str!("../../assets/report.css"),
        figures.len(),
        escape(name)
    );
    h += &run_info(data, &summary);
    h += &claims_section(data, &summary, claims_by)?;
    h += &explore_section(&summary);
    h += &tuned_section(data, &summary, &trained);
    h += &figures_section(&figures, &summary)?;
    h += "<h2>Data</h2>\n<p>The numbers as CSV: ";
    let mut links = vec![download("cells.csv", &batch::csv(&summary.batch()))];
    links.extend(
        figures
            .iter()
            .map(|f| download(&format!("{}.csv", f.name()), &f.csv())),
    );
    h += &links.join(", ");
    h += ".</p>\n";
    h += &parts(data, page);
    let _ = write!(
        h,
        "<h2>Sweep file</h2>\n<pre>{}</pre>\n",
        escape(&data.source)
    );
    // The data as JSON in the page; `</` escaped so no string ends the script.
    let json = serde_json::to_string(&json)?.replace("</", "<\\/");
    let _ = write!(
        h,
        "<script type=\"application/json\" id=\"hfsweep-data\">{json}</script>\n\
         <script type=\"application/json\" id=\"hfsweep-curves\">{explored}</script>\n<script>{}</script>\n</body></html>\n",
        include_str!("../../assets/report.js")
    );
    Ok(h)
}

/// The paper's claims against the sweep, and at each combination of levels
/// of `claims_by`.
fn claims_section(
    data: &Dataset,
    summary: &Summary,
    claims_by: &[String],
) -> anyhow::Result<String> {
    let mut h = String::new();
    h += "<h2>Against the paper (MODEL.md §8)</h2>\n";
    let (claims, scope) = paper_claims(summary, data.sweep.steps)?;
    if let Some(scope) = scope {
        let _ = writeln!(h, "<p class=\"note\">Note: {}.</p>", escape(&scope));
    }
    let claims = match claims {
        Ok(claims) => claims,
        Err(why) => {
            let _ = writeln!(
                h,
                "<p class=\"not-compared\">Not compared: {}.</p>",
                escape(&why.0)
            );
            Vec::new()
        }
    };
    if !claims.is_empty() {
        h += "<table><tr><th>claim</th><th>paper</th><th>here</th><th>verdict</th></tr>\n";
        for c in &claims {
            let _ = writeln!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"verdict\">{}</td></tr>",
                escape(c.claim),
                escape(&c.paper),
                escape(&c.ours),
                c.verdict
            );
        }
        h += "</table>\n";
    }
    if !claims_by.is_empty() {
        let levels = claims::claims_by(summary, data.sweep.steps, claims_by)?;
        h += &claims_matrix(&levels, claims_by);
    }
    Ok(h)
}

/// The explorer's heading, what it compares, and its page.
fn explore_section(summary: &Summary) -> String {
    let mut h = String::new();
    let compared = if summary.control_errors.is_empty() {
        format!("Nothing is compared: {}.", summary.control_rule)
    } else {
        let test = match summary.options.test {
            Test::T => "Welch's t-test (the paired t-test where a cell is paired with the control)",
            Test::Rank => "Mann–Whitney's U test (Wilcoxon's signed-rank test where a cell is paired with the control)",
        };
        format!(
            "Each cell is compared with {} by {test}, Holm-adjusted across cells (★: p < 0.05); each mean has a 95 % bootstrap interval.",
            summary
                .control_rule
                .replace("the control group: ", "the control group, ")
        )
    };
    let _ = writeln!(
        h,
        "<h2>Explore</h2>\n<p>Final error: the mean tracking error over the last half of each trial (rad). {} \
         Drag along an axis to select cells (click it to clear); click a row for its trials.</p>",
        escape(&compared)
    );
    h += include_str!("../../assets/report.html");
    h
}

/// For a sweep with tuned or population-trained groups: what their rows
/// are, the ladder and the lineage to download, each population's best
/// schedule, and those groups and the control compared in every condition
/// they share and over all of them (`summarize --compare`).
fn tuned_section(data: &Dataset, summary: &Summary, populations: &[Population]) -> String {
    let named = |pick: fn(&crate::sweep::Group) -> bool| -> Vec<String> {
        let groups = summary.groups.iter().filter(|g| pick(g));
        groups
            .map(|g| format!("<code>{}</code>", escape(&g.name)))
            .collect()
    };
    let (tuned, trained) = (named(|g| g.tune.is_some()), named(|g| g.pbt.is_some()));
    if tuned.is_empty() && trained.is_empty() {
        return String::new();
    }
    let mut h = String::from("<h2>Tuned groups</h2>\n");
    if !tuned.is_empty() {
        let _ = writeln!(
            h,
            "<p>Each condition of {} is searched by successive halving; its rows above are its winner's fresh trials, and the tuning figure below shows each search. The ladder, every configuration at every rung: {}.</p>",
            tuned.join(", "),
            download("tuning-ladder.csv", &batch::csv(&crate::analysis::ladder::batch(data)))
        );
        let edges = crate::analysis::ladder::winners_at_an_edge(data);
        if let Some(note) = crate::analysis::ladder::edge_note(&edges) {
            let _ = writeln!(
                h,
                "<p class=\"note\">{note}, where a wider range may hold a better one: {}.</p>",
                escape(&edges.join("; "))
            );
        }
    }
    if !trained.is_empty() {
        h += &populations_table(data, summary, &trained, populations);
    }
    match summary.versus(&compared(summary)) {
        Ok(v) => h += &versus_tables(&v),
        // (One tuned group and no control: nothing to compare it with.)
        Err(_) if compared(summary).len() < 2 => {}
        Err(e) => {
            let _ = writeln!(h, "<p class=\"note\">{}</p>", escape(&e.to_string()));
        }
    }
    h
}

/// The population-trained groups `trained`: what their rows are, each
/// condition's best member and its schedule (each key's value from each
/// step it changed at), and the lineage and `summarize --pbt` to download.
fn populations_table(
    data: &Dataset,
    summary: &Summary,
    trained: &[String],
    all: &[Population],
) -> String {
    use crate::analysis::lineage;
    let mut h = String::new();
    let _ = writeln!(
        h,
        "<p>Each condition of {} trains a population that learns its settings while it trains (docs/PBT.md); its rows above are its best member's schedule replayed on fresh trials, and the population figure below shows every member's settings. Every member's settings at every decision: {}; each best schedule interval by interval: {}.</p>",
        trained.join(", "),
        download("lineage.csv", &batch::csv(&lineage::table(all, data.sweep.steps))),
        download("pbt-schedules.csv", &batch::csv(&lineage::batch(all, data, summary)))
    );
    h += "<table><tr><th>group</th><th>condition</th><th>best member</th><th>its final error</th><th>population: min, median, max</th><th>best schedule (value from step)</th></tr>\n";
    for p in all {
        let mut errors: Vec<f64> = p.trained.errors.iter().flatten().copied().collect();
        errors.sort_by(f64::total_cmp);
        let best = p
            .trained
            .errors
            .get(p.trained.best as usize)
            .copied()
            .flatten();
        let shown = |x: Option<f64>| x.map_or("—".into(), |x| format!("{x:.4}"));
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}, {}, {}</td><td>{}</td></tr>",
            escape(&p.group),
            escape(&p.label),
            p.trained.best,
            shown(best),
            shown(errors.first().copied()),
            shown(crate::analysis::stats::median(&errors)),
            shown(errors.last().copied()),
            escape(&schedule(p, data.sweep.steps))
        );
    }
    h + "</table>\n"
}

/// A population's best schedule, key by key: each value and the step it
/// holds from, where it changes.
fn schedule(p: &crate::analysis::lineage::Population, steps: u32) -> String {
    let stretches = p.best_schedule(steps);
    let keys = p.keys.iter().enumerate().map(|(i, key)| {
        let mut changes: Vec<String> = Vec::new();
        let mut last = None;
        for s in &stretches {
            if last != Some(s.values[i]) {
                changes.push(format!("{:.3} ({})", s.values[i], s.from));
                last = Some(s.values[i]);
            }
        }
        format!("{key}: {}", changes.join(" → "))
    });
    keys.collect::<Vec<_>>().join("; ")
}

/// The groups the report compares in each condition: the tuned and
/// population-trained groups and the control, where there are any (else
/// none).
fn compared(summary: &Summary) -> Vec<String> {
    let tuned = (summary.groups.iter()).filter(|g| g.tune.is_some() || g.pbt.is_some());
    let control = summary.groups.iter().filter(|g| g.control);
    match tuned.clone().next() {
        Some(_) => tuned.chain(control).map(|g| g.name.clone()).collect(),
        None => Vec::new(),
    }
}

/// `compared`, where they can be compared (the tuned section says why
/// not): the groups of the report's figure of them.
fn drawn_versus(summary: &Summary) -> Vec<String> {
    let groups = compared(summary);
    match summary.comparable(&groups) {
        Ok(()) => groups,
        Err(_) => Vec::new(),
    }
}

/// A comparison's ranks in each condition, and its aggregates over all
/// the conditions, as tables; the whole table to download.
fn versus_tables(v: &crate::analysis::summary::Versus) -> String {
    let mut h = String::from("<table><tr>");
    for name in v.keys.iter().chain(&v.groups) {
        let _ = write!(h, "<th>{}</th>", escape(name));
    }
    h += "</tr>\n";
    for c in &v.conditions {
        h += "<tr>";
        for shown in &c.shown {
            let _ = write!(h, "<td>{}</td>", escape(shown));
        }
        for s in &c.groups {
            let mean = s.location.map_or(String::new(), |m| format!("{m:.4}"));
            let _ = write!(h, "<td>{mean} ({})</td>", s.rank);
        }
        h += "</tr>\n";
    }
    h += "</table>\n<table><tr><th>group</th><th>IQM over all conditions</th><th>wins</th><th>ties</th></tr>\n";
    let shown = |(x, ci): (f64, Option<(f64, f64)>)| match ci {
        Some((lo, hi)) => format!("{x:.4} [{lo:.4}, {hi:.4}]"),
        None => format!("{x:.4}"),
    };
    for (g, name) in v.groups.iter().enumerate() {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(name),
            shown(v.overall.iqm[g]),
            v.wins[g].0,
            v.wins[g].1
        );
    }
    h += "</table>\n<table><tr><th>A</th><th>B</th><th>P(A below B)</th></tr>\n";
    for (&(a, b), &p) in v.pairs.iter().zip(&v.overall.improvement) {
        let _ = writeln!(
            h,
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&v.groups[a]),
            escape(&v.groups[b]),
            shown(p)
        );
    }
    let _ = writeln!(
        h,
        "</table>\n<p class=\"note\">In each condition, each group's mean final error and its rank (1 is the lowest; groups whose Holm-adjusted difference is not below p = {} share a rank). IQM: the mean of the middle half of the final errors, every condition's trials pooled; P(A below B): in each condition, the chance that a trial of A ends below one of B (Mann–Whitney's U over the pairs), averaged; 95 % intervals by the stratified bootstrap (Agarwal et al., NeurIPS 2021). Every pair in every condition, with its test: {}.</p>",
        crate::analysis::summary::ALPHA,
        download("compare.csv", &batch::csv(&v.batch()))
    );
    h
}

/// Every figure with its caption, and a table per swept key.
fn figures_section(figures: &[Box<dyn Figure>], summary: &Summary) -> anyhow::Result<String> {
    let mut h = String::new();
    h += "<h2>Figures</h2>\n";
    for f in figures {
        let _ = writeln!(
            h,
            "<figure class=\"figure\">{}<figcaption>{}</figcaption></figure>",
            f.svg()?,
            escape(&f.title())
        );
    }
    // (A key only the control sets has no levels to pool.)
    for key in summary.varying.iter().filter(|k| summary.swept_outside(k)) {
        let _ = writeln!(
            h,
            "<h3>By {} (cells outside the control group pooled)</h3>",
            escape(key)
        );
        let levels = summary.marginal(std::slice::from_ref(key), Some(BINS))?;
        h += &table(&levels);
        // The groups `--by` leaves out, named as `summarize` names them.
        for note in levels.notes.iter().filter(|n| n.starts_with("--by ")) {
            let _ = writeln!(h, "<p class=\"note\">{}</p>", escape(note));
        }
    }
    Ok(h)
}
