//! The commands that read, merge or repair results directories.

use super::args::{ClaimsArgs, MergeArgs, PlotArgs, RepairArgs, ReportArgs, SummarizeArgs};
use super::{named_once, warn};
use super::{out, outln};
use hfsweep::output::summary;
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
    named_once("--claims-by", &claims_by)?;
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
    let cells = summary::summarize(&data, analysis.options())?;
    warn(&cells.notes);
    named_once("--by", &by)?;
    let levels = match by.is_empty() {
        false => {
            if let Ok((_, Some(scope))) = hfsweep::report::judged(&cells) {
                warn(&[scope]);
            }
            hfsweep::report::claims_by(&cells, data.sweep.steps, &by)?
        }
        true => {
            let (claims, scope) = hfsweep::report::paper_claims(&cells, data.sweep.steps)?;
            warn(&scope.into_iter().collect::<Vec<_>>());
            vec![(Vec::new(), claims)]
        }
    };
    out!("{}", hfsweep::report::render_claims(&levels, &by, format));
    Ok(())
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
    let data = Dataset::open(&dir)?;
    if tuning {
        warn(&data.warnings);
        if data.ladder().next().is_none() {
            let why = match data.sweep.groups.iter().any(|g| g.tune.is_some()) {
                true => "no tuned group has decided a rung yet (or `repair` rebuilt the manifest, which keeps no ladder: `run --resume` searches again, to the same decisions)",
                false => "its sweep tunes no group (a group tunes with a [group.tune] table)",
            };
            return Err(
                hfsweep::sweep::InputError::new(format!("{}: {why}", dir.display())).into(),
            );
        }
        out!("{}", hfsweep::output::ladder::render(&data, format));
        return Ok(());
    }
    let cells = summary::summarize(&data, analysis.options())?;
    if !compare.is_empty() {
        let [a, b] = compare.as_slice() else {
            return Err(hfsweep::sweep::InputError::new(format!(
                "--compare: {} groups given; give two, as --compare A,B",
                compare.len()
            ))
            .into());
        };
        warn(&cells.notes);
        out!("{}", cells.aggregates(a, b)?.render(format));
        return Ok(());
    }
    if importance {
        if analysis.failures == summary::Failures::Worst {
            return Err(hfsweep::sweep::InputError::new(
                "--importance splits the variance of finite errors: --failures worst (+∞) has none; use exclude or as-error=X",
            )
            .into());
        }
        warn(&cells.notes);
        let shares = hfsweep::output::importance::importance(&cells, bins as usize);
        warn(&shares.notes);
        out!("{}", shares.render(format));
        return Ok(());
    }
    named_once("--by", &by)?;
    let table = if by.is_empty() {
        cells
    } else {
        cells.marginal(&by, Some(bins as usize))?
    };
    warn(&table.notes);
    say!("{}", table.control_rule);
    out!("{}", table.render(format));
    Ok(())
}
