//! Groups compared in each condition (`plot --compare A,B,C`): a panel per
//! condition, faceted over up to two of the keys that tell conditions
//! apart (the rest pooled, as the title says), each group a point with its
//! 95 % interval and the control group a band. The numbers are
//! `summarize --compare`'s conditions, pooled where a key is.

use super::{excluded, plot_error, span, Chart, Lost, MAX_COLUMNS, MAX_ROWS, PALETTE};
use crate::analysis::summary::{CellSummary, Summary};
use crate::model::params::SPECS;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::fmt::Write;

/// A group's point in one panel.
pub struct Mark {
    pub n: usize,
    pub diverged: usize,
    pub failed: usize,
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
}

/// One panel: the facet keys' values (as read), and each group's mark.
pub struct Panel {
    pub values: Vec<String>,
    pub marks: Vec<Option<Mark>>,
}

/// The figure: the groups drawn as points, the facet keys (columns, then
/// rows), the keys pooled, and the control's band.
pub struct Versus {
    pub groups: Vec<String>,
    pub facets: Vec<String>,
    pub pooled: Vec<String>,
    pub panels: Vec<Panel>,
    pub control: Option<(String, (f64, f64, f64))>,
    pub lost: Lost,
}

impl Versus {
    /// The figure of groups `names`, as `summarize --compare` compares them
    /// (the same conditions, refused for the same reasons).
    pub fn of(summary: &Summary, given: &[String]) -> anyhow::Result<Versus> {
        let versus = summary.versus(given)?;
        let names = &versus.groups;
        let control: Vec<&String> = names
            .iter()
            .filter(|g| summary.group(g).is_some_and(|g| g.control))
            .collect();
        let groups: Vec<String> = names
            .iter()
            .filter(|g| !control.contains(g))
            .cloned()
            .collect();
        let facets: Vec<String> = versus.keys.iter().take(2).cloned().collect();
        let index: Vec<usize> = facets
            .iter()
            .map(|k| SPECS.iter().position(|s| s.name == k).expect("a parameter"))
            .collect();
        let mut panels: Vec<Panel> = Vec::new();
        let mut raw: Vec<Vec<String>> = Vec::new();
        for c in &versus.conditions {
            let at = c.values[..facets.len()].to_vec();
            if !raw.contains(&at) {
                raw.push(at);
                panels.push(Panel {
                    values: c.shown[..facets.len()].to_vec(),
                    marks: Vec::new(),
                });
            }
        }
        let mut lost = Lost::default();
        for (panel, at) in panels.iter_mut().zip(&raw) {
            for g in &groups {
                let own: Vec<&CellSummary> =
                    summary.cells.iter().filter(|c| &c.group == g).collect();
                let mut pooled = CellSummary::empty(0, g, Vec::new());
                for c in own.iter().filter(|c| {
                    own.len() == 1 || index.iter().zip(at).all(|(&i, v)| c.values[i] == *v)
                }) {
                    pooled.pool(c);
                }
                pooled.finish();
                lost = Lost::of([&pooled]).plus(lost);
                panel.marks.push(pooled.mean.map(|mean| {
                    let (lo, hi) = pooled.ci.unwrap_or((mean, mean));
                    Mark {
                        n: pooled.n,
                        diverged: pooled.diverged,
                        failed: pooled.failed,
                        mean,
                        lo,
                        hi,
                    }
                }));
            }
        }
        let control = control.first().map(|name| {
            let mut c = CellSummary::empty(0, name, Vec::new());
            for cell in summary.cells.iter().filter(|c| &&c.group == name) {
                c.pool(cell);
            }
            c.finish();
            lost = Lost::of([&c]).plus(lost);
            let mean = c.mean.unwrap_or(f64::NAN);
            let (lo, hi) = c.ci.unwrap_or((mean, mean));
            (name.to_string(), (mean, lo, hi))
        });
        Ok(Versus {
            groups,
            pooled: versus.keys[facets.len()..].to_vec(),
            facets,
            panels,
            control,
            lost,
        })
    }

    /// The facet keys' levels in order of appearance: (columns, rows).
    fn grid(&self) -> (Vec<&String>, Vec<&String>) {
        let mut levels: [Vec<&String>; 2] = Default::default();
        for p in &self.panels {
            for (k, v) in p.values.iter().enumerate() {
                if !levels[k].contains(&v) {
                    levels[k].push(v);
                }
            }
        }
        let [columns, rows] = levels;
        (columns, rows)
    }

    /// The panels' places: (column, row) of each.
    fn place(&self, p: &Panel) -> (usize, usize) {
        let (columns, rows) = self.grid();
        let at = |levels: &[&String], k: usize| {
            p.values
                .get(k)
                .and_then(|v| levels.iter().position(|l| *l == v))
                .unwrap_or(0)
        };
        (at(&columns, 0), at(&rows, 1))
    }
}

impl Chart for Versus {
    fn name(&self) -> &'static str {
        "versus"
    }

    fn size(&self) -> (u32, u32) {
        let (columns, rows) = self.grid();
        let (c, r) = (
            columns.len().clamp(1, MAX_COLUMNS) as u32,
            rows.len().clamp(1, MAX_ROWS) as u32,
        );
        ((340 * c).max(1200), 60 + 300 * r)
    }

    fn title(&self) -> String {
        let band = match &self.control {
            Some((name, _)) => format!("; band: {name}"),
            None => String::new(),
        };
        let pooled = match self.pooled.is_empty() {
            true => String::new(),
            false => format!("; pooled over {}", self.pooled.join(", ")),
        };
        format!(
            "The groups in each condition (mean, 95 % interval{band}){pooled}{}",
            excluded(self.lost)
        )
    }

    fn csv(&self) -> String {
        let mut s = String::new();
        for key in &self.facets {
            let _ = write!(s, "{key},");
        }
        s += "group,n,diverged,failed,mean,ci_low,ci_high,control_mean,control_ci_low,control_ci_high\n";
        let (cm, clo, chi) = self
            .control
            .as_ref()
            .map_or((f64::NAN, f64::NAN, f64::NAN), |c| c.1);
        for p in &self.panels {
            for (g, mark) in self.groups.iter().zip(&p.marks) {
                let Some(m) = mark else { continue };
                for v in &p.values {
                    let _ = write!(s, "{},", crate::table::batch::csv_field(v));
                }
                let _ = writeln!(
                    s,
                    "{},{},{},{},{},{},{},{cm},{clo},{chi}",
                    crate::table::batch::csv_field(g),
                    m.n,
                    m.diverged,
                    m.failed,
                    m.mean,
                    m.lo,
                    m.hi
                );
            }
        }
        s
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> anyhow::Result<()> {
        let (columns, rows) = self.grid();
        let (nc, nr) = (
            columns.len().clamp(1, MAX_COLUMNS),
            rows.len().clamp(1, MAX_ROWS),
        );
        let band = self.control.as_ref().map(|c| c.1);
        let marks = self.panels.iter().flat_map(|p| p.marks.iter().flatten());
        let (lo, hi) = span(
            marks
                .map(|m| (m.lo, m.hi))
                .chain(band.map(|(_, lo, hi)| (lo, hi))),
        );
        let areas = root.split_evenly((nr, nc));
        for p in &self.panels {
            let (c, r) = self.place(p);
            if c >= nc || r >= nr {
                continue;
            }
            let title: Vec<String> = self
                .facets
                .iter()
                .zip(&p.values)
                .map(|(k, v)| format!("{k} = {v}"))
                .collect();
            self.panel(&areas[r * nc + c], p, &title.join(", "), band, lo..hi)?;
        }
        Ok(())
    }
}

impl Versus {
    /// One condition's panel: each group a point with its interval, side
    /// by side and named below, over the control's band.
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        p: &Panel,
        title: &str,
        band: Option<(f64, f64, f64)>,
        errors: std::ops::Range<f64>,
    ) -> anyhow::Result<()> {
        let x1 = self.groups.len() as f64 - 0.5;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(-0.5..x1, errors)
            .map_err(plot_error)?;
        let names = self.groups.clone();
        let label = move |v: &f64| {
            let k = v.round();
            match (v - k).abs() < 1e-9 && k >= 0.0 {
                true => names.get(k as usize).cloned().unwrap_or_default(),
                false => String::new(),
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .light_line_style(WHITE)
            .x_labels(self.groups.len().max(1) + 1)
            .x_label_formatter(&label)
            .y_desc("final tracking error (rad)")
            .draw()
            .map_err(plot_error)?;
        if let Some((mean, lo, hi)) = band {
            let grey = RGBColor(200, 200, 200).mix(0.5).filled();
            chart
                .draw_series([Rectangle::new([(-0.5, lo), (x1, hi)], grey)])
                .map_err(plot_error)?;
            let line = RGBColor(150, 150, 150).stroke_width(1);
            chart
                .draw_series(LineSeries::new([(-0.5, mean), (x1, mean)], line))
                .map_err(plot_error)?;
        }
        for (g, mark) in p.marks.iter().enumerate() {
            let Some(m) = mark else { continue };
            let colour = PALETTE[g % PALETTE.len()];
            let bar = ErrorBar::new_vertical(g as f64, m.lo, m.mean, m.hi, colour.filled(), 10);
            chart.draw_series([bar]).map_err(plot_error)?;
            chart
                .draw_series([Circle::new((g as f64, m.mean), 4, colour.filled())])
                .map_err(plot_error)?;
        }
        Ok(())
    }
}
