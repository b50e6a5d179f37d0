//! The commands that read, merge or repair results directories.

use super::args::{ClaimsArgs, MergeArgs, PlotArgs, RepairArgs, ReportArgs, SummarizeArgs};
use super::warn;
use super::{out, outln};
use hfsweep::analysis::summary;
use hfsweep::answers::{self, Question};
use hfsweep::output::Dataset;
use hfsweep::say;

pub fn plot(args: PlotArgs) -> anyhow::Result<()> {
    let PlotArgs {
        dir,
        out,
        by,
        x,
        y,
        bins,
        compare,
    } = args;
    let out = out.unwrap_or_else(|| dir.join("figures"));
    let bins = Some(bins as usize);
    let request = hfsweep::plot::Request {
        by,
        x,
        y,
        bins,
        compare,
    };
    let mut data = Dataset::open(&dir)?;
    let summary = summary::summarize(&data, summary::Options::default())?;
    warn(&summary.notes);
    let curves = data.read(hfsweep::output::CURVES)?;
    // Drawing takes a while: writers need not wait for it.
    data.done_reading();
    let figures = hfsweep::plot::figures(curves, &summary, &request)?;
    for path in hfsweep::plot::write(&figures, &out)? {
        outln!("{}", path.display());
    }
    Ok(())
}

pub fn report(args: ReportArgs) -> anyhow::Result<()> {
    let ReportArgs {
        dir,
        out,
        claims_by,
        analysis,
    } = args;
    let out = out.unwrap_or_else(|| dir.join("report.html"));
    let data = Dataset::open(&dir)?;
    warn(&data.warnings);
    answers::named_once("--claims-by", &claims_by)?;
    let page = hfsweep::report::html(&data, &out, &claims_by, analysis.options())?;
    hfsweep::output::write_file_atomic(&out, page.as_bytes())?;
    outln!("{}", out.display());
    Ok(())
}

pub fn claims(args: ClaimsArgs) -> anyhow::Result<()> {
    let ClaimsArgs {
        dir,
        by,
        format,
        analysis,
    } = args;
    let data = Dataset::open(&dir)?;
    print(&answers::claims(&data, &by, analysis.options())?, format)
}

pub fn merge(args: MergeArgs) -> anyhow::Result<()> {
    let MergeArgs {
        dirs,
        out,
        force,
        lock_timeout,
    } = args;
    let merged = hfsweep::merge::merge(&dirs, &out, force, lock_timeout)?;
    warn(&merged.warnings);
    say!("{}", merged.summary);
    Ok(())
}

pub fn repair(args: RepairArgs) -> anyhow::Result<()> {
    let RepairArgs { dir, lock_timeout } = args;
    let repaired = hfsweep::repair::repair(&dir, lock_timeout)?;
    warn(&repaired.notes);
    for line in &repaired.lines {
        outln!("{line}");
    }
    Ok(())
}

pub fn summarize(args: SummarizeArgs) -> anyhow::Result<()> {
    let SummarizeArgs {
        dir,
        by,
        bins,
        importance,
        tuning,
        compare,
        format,
        analysis,
    } = args;
    let question = if tuning {
        Question::Tuning
    } else if !compare.is_empty() {
        Question::Compare(compare)
    } else if importance {
        Question::Importance
    } else {
        Question::By(by)
    };
    let data = Dataset::open(&dir)?;
    print(
        &answers::summarize(&data, question, bins, analysis.options())?,
        format,
    )
}

/// An answer's notes as warnings and its control rule on standard error,
/// its table on standard output.
fn print(answer: &answers::Answer, format: summary::Format) -> anyhow::Result<()> {
    warn(&answer.notes);
    if let Some(rule) = &answer.rule {
        say!("{rule}");
    }
    out!("{}", answer.render(format));
    Ok(())
}
