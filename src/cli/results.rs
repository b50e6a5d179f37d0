//! The commands that read, merge or repair results directories.

use super::args::{
    ClaimsArgs, FitArgs, MergeArgs, PlotArgs, RepairArgs, ReportArgs, SummarizeArgs,
};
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
        pbt,
        fail,
    } = args;
    let request = hfsweep::plot::Request {
        by,
        x,
        y,
        bins: Some(bins as usize),
        compare: compare.as_ref().is_some_and(Vec::is_empty),
        versus: compare.unwrap_or_default(),
        fail_above: fail.fail_above,
        pbt,
    };
    for path in hfsweep::plot::draw(&dir, out.as_deref(), &request, warn)? {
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
    let options = analysis.options();
    let out = hfsweep::report::write(&dir, out.as_deref(), &claims_by, options, warn)?;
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

pub fn fit(args: FitArgs) -> anyhow::Result<()> {
    let FitArgs {
        log,
        out,
        force,
        model,
        models,
        format,
    } = args;
    let upto = hfsweep::fit::MODEL_NAMES
        .iter()
        .position(|m| *m == model)
        .expect("clap checked the name");
    if let Some(out) = out.as_deref().filter(|o| o.exists() && !force) {
        return Err(hfsweep::sweep::InputError::in_origin(
            out.display(),
            "exists; choose another --out or pass --force to replace it",
        )
        .into());
    }
    let (logs, notes) = hfsweep::fit::read(&log)?;
    warn(&notes);
    let fitted = hfsweep::fit::fit(&logs, upto)?;
    if let Some(out) = &out {
        let name = hfsweep::fit::person::name_of(&log);
        let steps = logs
            .iter()
            .flat_map(|l| &l.trials)
            .map(|t| t.steps())
            .max()
            .unwrap_or(1);
        let text = hfsweep::fit::person::sweep_text(&name, &fitted, steps as u32, 1);
        // What it writes must run as it is.
        hfsweep::sweep::Sweep::parse(&text, &out.display().to_string())?;
        hfsweep::output::write_file_atomic(out, text.as_bytes())?;
        say!("wrote {}", out.display());
    }
    let answer = match models {
        true => hfsweep::fit::table::models(&fitted),
        false => hfsweep::fit::table::parameters(&fitted),
    };
    print(&answer, format)
}

pub fn summarize(args: SummarizeArgs) -> anyhow::Result<()> {
    let SummarizeArgs {
        dir,
        by,
        bins,
        importance,
        tuning,
        pbt,
        compare,
        format,
        analysis,
    } = args;
    // The flags' conflicts are clap's: one is given.
    let compare = (!compare.is_empty()).then_some(compare);
    let question = Question::asked(by, importance, [tuning, pbt], compare)?;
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
