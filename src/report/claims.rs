//! The paper's claims (MODEL.md §8) against a sweep of its factors: its
//! reported numbers beside ours, with a verdict per claim.

use super::verdict::{Claim, Claims, NotCompared, Verdict};
use crate::analysis::stats::welch;
use crate::analysis::summary::{level_order, shortest, Bins, CellSummary, Summary};
use crate::plot::FACTORS;
use crate::sweep::Method;
use std::collections::BTreeMap;

/// Mean ± SEM and n, and how many trials diverged or failed where any did.
fn pm(c: &CellSummary) -> String {
    let n = match (c.diverged, c.failed) {
        (0, 0) => format!("n = {}", c.n),
        (d, 0) => format!("n = {}, {d} diverged", c.n),
        (0, f) => format!("n = {}, {f} failed", c.n),
        (d, f) => format!("n = {}, {d} diverged, {f} failed", c.n),
    };
    match (c.mean, c.sem) {
        (Some(m), Some(s)) => format!("{m:.3} ± {s:.3} ({n})"),
        (Some(m), None) => format!("{m:.3} ({n})"),
        _ => "—".into(),
    }
}

/// Whether a mean ± SEM lies within two combined standard errors of the
/// paper's mean ± SEM.
fn agrees(c: &CellSummary, paper: (f64, f64)) -> Verdict {
    match (c.mean, c.sem) {
        (Some(m), Some(s)) if (m - paper.0).abs() <= 2.0 * (s * s + paper.1 * paper.1).sqrt() => {
            Verdict::Agrees
        }
        (Some(_), _) => Verdict::Differs,
        _ => Verdict::NoData,
    }
}

/// The best of many noisy cells, without the winner's curse: each cell's
/// finished trials are split by turns in replicate order, the best cell is
/// chosen on the first half and its error estimated on the second, which the
/// choice did not see. (Replicate order, so that a sharded directory and its
/// merge choose alike.)
fn best_held_out<'a>(cells: &[&'a CellSummary]) -> Option<(&'a CellSummary, CellSummary)> {
    let half = |c: &CellSummary, parity: usize| -> Vec<f64> {
        c.errors.iter().skip(parity).step_by(2).copied().collect()
    };
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let best = cells
        .iter()
        .filter(|c| c.errors.len() >= SPLIT)
        .min_by(|a, b| mean(&half(a, 0)).total_cmp(&mean(&half(b, 0))))?;
    let mut held_out = (*best).clone();
    held_out.errors = half(best, 1);
    held_out.n = held_out.errors.len();
    // (Its diverged trials belong to neither half; the cell's row counts them.)
    held_out.diverged = 0;
    (held_out.mean, held_out.sem) = crate::analysis::stats::mean_sem(&held_out.errors);
    Some((best, held_out))
}

/// The fewest trials a cell needs to take part in the choice of the best:
/// two to choose on and two to estimate with (a mean of one and a test of
/// one are no estimate; the smallest cells would win by noise alone).
const SPLIT: usize = 4;

/// The paper's trials: 10 000 steps, whose last half gives the final error.
pub const PAPER_STEPS: u32 = 10_000;

/// The paper's claims (MODEL.md §8) judged on the groups of `summary` that
/// sweep its three factors as a grid (a random group's in terciles), with
/// its trial length and a control group; for another sweep, why they are
/// not compared; and which groups were left out (`judged`). A table of
/// checks, each its own function, the three directions from `DIRECTIONS`.
pub fn paper_claims(summary: &Summary, steps: u32) -> anyhow::Result<(Claims, Option<String>)> {
    let (summary, scope) = match judged(summary) {
        Ok(judged) => judged,
        Err(why) => return Ok((Err(why), None)),
    };
    let summary = &summary;
    if let Some(why) = cannot_judge(summary, steps) {
        return Ok((Err(NotCompared(why)), scope));
    }
    let pooled = summary.control_group();
    // Every feedback cell with a trial counted, tested or not (a mean of +∞
    // under --failures worst has no t-test, and is still the worst).
    let feedback: Vec<&CellSummary> = summary
        .cells
        .iter()
        .filter(|c| !c.control && c.n > 0)
        .collect();
    let mut claims = vec![control_claim(&pooled)];
    claims.extend(best_and_helps(summary, &pooled, &feedback));
    claims.extend(worst_claim(summary, &feedback));
    for &(factor, claim, paper, want) in DIRECTIONS {
        claims.push(direction(summary, factor, claim, paper, want)?);
    }
    Ok((Ok(claims), scope))
}

/// The factors whose effect the paper states: the claim, its words, its shape.
const DIRECTIONS: &[(&str, &str, &str, Shape)] = &[
    (
        "p_feedback",
        "effect of P(feedback)",
        "lower P(feedback) did better",
        Shape::LowestBest,
    ),
    (
        "p_correct",
        "effect of P(correct)",
        "little effect in the tested range",
        Shape::Flat,
    ),
    (
        "smear",
        "effect of smear",
        "an intermediate smear was best",
        Shape::MiddleBest,
    ),
];

/// Bins of a random group's factor for the claims: terciles, as the
/// paper's three levels.
const TERCILES: usize = 3;

/// The cells the claims are judged on, and which groups were left out and
/// why: the control, every grid group whose p_feedback, p_correct and smear
/// form a grid (of at least 2 × 2 × 3 levels, whatever else it sweeps),
/// every random group that crosses such a grid, its samples pooled at each
/// point of it (`claims --by sample` judges each sample alone), and every
/// random group that draws all three, its cells pooled by the factors'
/// terciles into the cells of a 3 × 3 × 3 grid. Where no group qualifies,
/// why not.
pub fn judged(summary: &Summary) -> Result<(Summary, Option<String>), NotCompared> {
    let members = |g: &crate::sweep::Group| -> Vec<&CellSummary> {
        let of = summary
            .cells
            .iter()
            .filter(|c| c.group == g.name && !c.control);
        of.collect()
    };
    let groups: Vec<(&crate::sweep::Group, Result<(), String>)> = summary
        .groups
        .iter()
        .filter(|g| !g.control && !members(g).is_empty())
        .map(|g| (g, qualifies(g, &members(g))))
        .collect();
    // A random group's terciles are not levels of a grid's factors: with a
    // grid to judge, it is left out rather than mixed in.
    let grid = groups.iter().any(|(g, ok)| gridded(g) && ok.is_ok());
    let mut cells: Vec<CellSummary> = summary
        .cells
        .iter()
        .filter(|c| c.control)
        .cloned()
        .collect();
    let (mut kept, mut why_not) = (Vec::new(), Vec::new());
    for (g, ok) in groups {
        match (ok, g.method) {
            (_, Method::Tune) => why_not.push(format!(
                "`{}` tunes inside each condition (its winners are compared in `summarize`)",
                g.name
            )),
            (_, Method::Pbt) => why_not.push(format!(
                "`{}` trains a population inside each condition (`summarize --pbt` shows its schedules)",
                g.name
            )),
            (Err(why), _) => why_not.push(why),
            (Ok(()), Method::Random) if grid && !gridded(g) => why_not.push(format!(
                "`{}` is a random group, judged only in a sweep without a grid group (its terciles are not the grid's levels)",
                g.name
            )),
            (Ok(()), method) => {
                kept.push(g.name.as_str());
                match method {
                    Method::Grid => cells.extend(members(g).into_iter().cloned()),
                    Method::Random if gridded(g) => {
                        cells.extend(pooled_by_factors(&members(g), None))
                    }
                    Method::Random => cells.extend(pooled_by_factors(&members(g), Some(TERCILES))),
                    Method::Tune | Method::Pbt => unreachable!("left out above"),
                }
            }
        }
    }
    if kept.is_empty() {
        return Err(NotCompared(match why_not.is_empty() {
            true => "this sweep does not vary the paper's p_feedback, p_correct and smear over its feedback cells".into(),
            false => format!("no group varies the paper's p_feedback, p_correct and smear as a grid: {}", why_not.join("; ")),
        }));
    }
    let note = (!why_not.is_empty()).then(|| {
        format!(
            "the paper's claims are judged on {} and the control; left out: {}",
            kept.join(", "),
            why_not.join("; ")
        )
    });
    let mut judged = summary.clone();
    judged.cells = cells;
    Ok((judged.recompared(), note))
}

/// Whether group `g`'s cells `members` vary the paper's three factors
/// enough to judge its claims on (a grid group's as a full grid), or why not.
fn qualifies(g: &crate::sweep::Group, members: &[&CellSummary]) -> Result<(), String> {
    let missing: Vec<&str> = FACTORS
        .iter()
        .copied()
        .filter(|f| !g.keys.iter().any(|k| k == f))
        .collect();
    let levels = |f: &str| -> usize {
        let mut seen: Vec<&String> = members.iter().filter_map(|c| c.params.get(f)).collect();
        seen.sort();
        seen.dedup();
        seen.len()
    };
    let few: Vec<&str> = FACTORS
        .iter()
        .copied()
        .filter(|f| levels(f) < if *f == "smear" { 3 } else { 2 })
        .collect();
    let mut combinations: Vec<Vec<&String>> = members
        .iter()
        .map(|c| FACTORS.iter().filter_map(|f| c.params.get(*f)).collect())
        .collect();
    combinations.sort();
    combinations.dedup();
    let full = combinations.len() == FACTORS.iter().map(|f| levels(f)).product::<usize>();
    if !missing.is_empty() {
        Err(format!(
            "`{}` does not vary the paper's {}",
            g.name,
            missing.join(", ")
        ))
    } else if !few.is_empty() {
        Err(format!(
            "`{}` does not vary the paper's {} over enough levels (two at least, three for smear)",
            g.name,
            few.join(", ")
        ))
    } else if gridded(g) && !full {
        Err(format!(
            "`{}`'s p_feedback, p_correct and smear are not a full grid",
            g.name
        ))
    } else {
        Ok(())
    }
}

/// Whether group `g` gives the paper's factors as a grid: its own, or the
/// one its samples cross.
fn gridded(g: &crate::sweep::Group) -> bool {
    g.method == Method::Grid || FACTORS.iter().all(|f| g.cross.iter().any(|k| k == f))
}

/// A random group's cells pooled by each factor's values, or by their
/// `bins` quantiles (terciles): each combination one cell, its factors'
/// values the bins' labels (`summarize --by` bins alike).
fn pooled_by_factors(members: &[&CellSummary], bins: Option<usize>) -> Vec<CellSummary> {
    let bins: Vec<Option<Bins>> = FACTORS
        .iter()
        .map(|f| {
            let values: Option<Vec<f64>> =
                members.iter().map(|c| c.params[*f].parse().ok()).collect();
            Bins::of(&values?, bins?)
        })
        .collect();
    // A factor with three values or fewer keeps them as its levels.
    let distinct: Vec<Vec<&String>> = FACTORS
        .iter()
        .map(|f| {
            let mut v: Vec<&String> = members.iter().map(|c| &c.params[*f]).collect();
            v.sort_by(|a, b| level_order(a, b));
            v.dedup();
            v
        })
        .collect();
    let mut pooled: BTreeMap<Vec<usize>, CellSummary> = BTreeMap::new();
    for c in members {
        let at: Vec<(usize, String)> = FACTORS
            .iter()
            .zip(&bins)
            .zip(&distinct)
            .map(|((f, b), distinct)| {
                let v = &c.params[*f];
                match (b, v.parse::<f64>()) {
                    (Some(b), Ok(x)) => {
                        let k = b.of_value(x);
                        (k, b.labels[k].clone())
                    }
                    _ => (
                        distinct
                            .iter()
                            .position(|d| *d == v)
                            .expect("its own value"),
                        v.clone(),
                    ),
                }
            })
            .collect();
        let key: Vec<usize> = at.iter().map(|(k, _)| *k).collect();
        let cell = pooled.entry(key).or_insert_with(|| {
            let mut p = CellSummary::empty(0, &c.group, c.values.clone());
            p.params = c.params.clone();
            for (f, (_, label)) in FACTORS.iter().zip(&at) {
                p.params.insert(f.to_string(), label.clone());
                let (i, _) = crate::model::params::spec(f).expect("a factor is a parameter");
                p.values[i] = label.clone();
            }
            p
        });
        cell.cell ^= c.cell;
        cell.pool(c);
    }
    pooled
        .into_values()
        .map(|mut c| {
            c.finish_means();
            c
        })
        .collect()
}

/// Why the paper's claims cannot be judged on the cells `judged` keeps, if
/// they cannot.
fn cannot_judge(summary: &Summary, steps: u32) -> Option<String> {
    if steps != PAPER_STEPS {
        return Some(format!(
            "its trials run {steps} steps, the paper's {PAPER_STEPS}: their final errors are not comparable"
        ));
    }
    if summary.control_group().errors.is_empty() {
        return Some("it has no control group to set the feedback cells against".into());
    }
    None
}

/// The control group against the paper's.
fn control_claim(pooled: &CellSummary) -> Claim {
    let verdict = agrees(pooled, (0.22, 0.02));
    Claim {
        key: "control",
        claim: "control group (no feedback)",
        paper: "0.22 ± 0.02 (n = 60)".into(),
        ours: pm(pooled),
        verdict,
        statistic: pooled.mean.unwrap_or(f64::NAN),
    }
}

/// The best feedback condition, chosen on half of each cell's trials and
/// estimated on the other half, and whether it beats the control.
fn best_and_helps(
    summary: &Summary,
    pooled: &CellSummary,
    feedback: &[&CellSummary],
) -> Vec<Claim> {
    let (best_claim, helps_claim) = (
        ("best feedback condition", "0.12 ± 0.01 (n = 7)"),
        (
            "feedback helps: the best condition below the control group",
            "0.12 against 0.22",
        ),
    );
    let small = feedback.iter().filter(|c| c.errors.len() < SPLIT).count();
    let Some((best, held_out)) = best_held_out(feedback) else {
        let most = feedback.iter().map(|c| c.errors.len()).max().unwrap_or(0);
        let ours = format!(
            "too few trials per cell: at most {most}, and choosing on one half and estimating on the other needs {SPLIT}"
        );
        let no_data = |key, (claim, paper): (&'static str, &str)| Claim {
            key,
            claim,
            paper: paper.into(),
            ours: ours.clone(),
            verdict: Verdict::NoData,
            statistic: f64::NAN,
        };
        return match feedback.is_empty() {
            true => Vec::new(),
            false => vec![no_data("best", best_claim), no_data("helps", helps_claim)],
        };
    };
    let verdict = agrees(&held_out, (0.12, 0.01));
    let left_out = match small {
        0 => String::new(),
        n => format!(
            "; {} of fewer than {SPLIT} trials left out",
            crate::output::plural(n, "cell")
        ),
    };
    let best = Claim {
        key: "best",
        claim: best_claim.0,
        paper: best_claim.1.into(),
        ours: format!(
            "{} at {} (chosen on half of each cell's trials, estimated on the other half{left_out})",
            pm(&held_out),
            cell_name(summary, best)
        ),
        verdict,
        statistic: held_out.mean.unwrap_or(f64::NAN),
    };
    let control = summary.control();
    let difference = held_out.mean.zip(pooled.mean).map(|(b, c)| b - c);
    let p = welch(&held_out.errors, &control).map(|(_, _, p)| p);
    let better = difference.is_some_and(|d| d < 0.0) && p.is_some_and(|p| p < 0.05);
    let helps = Claim {
        key: "helps",
        claim: helps_claim.0,
        paper: helps_claim.1.into(),
        ours: format!(
            "{:+.3} on the held-out half ({})",
            difference.unwrap_or(f64::NAN),
            welch_p(p)
        ),
        verdict: Verdict::of(better),
        statistic: difference.unwrap_or(f64::NAN),
    };
    vec![best, helps]
}

/// The paper's worst condition, and whether it is ours.
fn worst_claim(summary: &Summary, feedback: &[&CellSummary]) -> Option<Claim> {
    let paper_worst = feedback.iter().find(|c| {
        [("p_feedback", 0.09), ("p_correct", 0.9), ("smear", 0.9)]
            .iter()
            .all(|(k, v)| {
                c.params[*k]
                    .parse::<f64>()
                    .is_ok_and(|x| (x - v).abs() < 1e-9)
            })
    });
    let (pw, worst) = (paper_worst?, feedback.iter().max_by(|a, b| by_mean(a, b))?);
    let same = pw.cell == worst.cell;
    // Its place from the worst: 1 where it is the worst.
    let rank = 1 + feedback.iter().filter(|c| by_mean(c, pw).is_gt()).count();
    Some(Claim {
        key: "worst",
        claim: "worst condition: P(feedback) 0.09, P(correct) 0.9, smear 0.9",
        paper: "0.38 ± 0.18 (n = 4), the worst".into(),
        ours: format!(
            "{}; our worst is {} at {}",
            pm(pw),
            pm(worst),
            cell_name(summary, worst)
        ),
        verdict: match same {
            true => Verdict::AlsoOurWorst,
            false => Verdict::NotOurWorst,
        },
        statistic: rank as f64,
    })
}

/// A factor's effect on the final error, judged against the shape the paper states.
fn direction(
    summary: &Summary,
    factor: &'static str,
    claim: &'static str,
    paper: &str,
    want: Shape,
) -> anyhow::Result<Claim> {
    let levels = summary.marginal_means(&[factor.to_string()], None)?;
    // Each level in the fewest digits that tell the levels apart, or its bin.
    let values: Option<Vec<f64>> = levels
        .cells
        .iter()
        .map(|c| c.params[factor].parse().ok())
        .collect();
    let labels = match values {
        Some(values) => shortest(&values),
        None => levels
            .cells
            .iter()
            .map(|c| c.params[factor].clone())
            .collect(),
    };
    let means: Vec<String> = labels
        .iter()
        .zip(&levels.cells)
        .map(|(v, c)| format!("{v} → {:.4}", c.mean.unwrap_or(f64::NAN)))
        .collect();
    let (first, last) = (&levels.cells[0], &levels.cells[levels.cells.len() - 1]);
    let tested = welch(&first.errors, &last.errors).map(|(_, _, p)| p);
    let p = tested.unwrap_or(f64::NAN);
    let lowest = levels
        .cells
        .iter()
        .enumerate()
        .min_by(|a, b| by_mean(a.1, b.1))
        .map_or(0, |(i, _)| i);
    let ok = match want {
        Shape::LowestBest => lowest == 0,
        Shape::Flat => p > 0.05,
        Shape::MiddleBest => lowest > 0 && lowest + 1 < levels.cells.len(),
    };
    // The lowest level's mean less the best other's (< 0: lowest
    // best); the p-value; the best inner level's mean less the
    // better end's (< 0: middle best).
    let mean = |c: &CellSummary| c.mean.unwrap_or(f64::NAN);
    let best_of = |cs: &[CellSummary]| cs.iter().map(mean).fold(f64::INFINITY, f64::min);
    let n = levels.cells.len();
    let statistic = match want {
        Shape::LowestBest => mean(first) - best_of(&levels.cells[1..]),
        Shape::Flat => p,
        Shape::MiddleBest if n > 2 => {
            best_of(&levels.cells[1..n - 1]) - mean(first).min(mean(last))
        }
        Shape::MiddleBest => f64::NAN,
    };
    Ok(Claim {
        key: factor,
        claim,
        paper: paper.into(),
        ours: format!(
            "{} (lowest vs highest level: {})",
            means.join(", "),
            welch_p(tested)
        ),
        // Flatness rests on the test: without one, there is no verdict.
        verdict: match (want, tested) {
            (Shape::Flat, None) => Verdict::NoData,
            _ => Verdict::of(ok),
        },
        statistic,
    })
}

/// Welch's p as a claim states it, or why there is none.
fn welch_p(p: Option<f64>) -> String {
    match p {
        Some(p) => format!("Welch p = {p:.2e}"),
        None => "too few trials for Welch's test".into(),
    }
}

fn by_mean(a: &CellSummary, b: &CellSummary) -> std::cmp::Ordering {
    let m = |c: &CellSummary| c.mean.unwrap_or(f64::INFINITY);
    m(a).total_cmp(&m(b))
}

#[derive(Clone, Copy)]
enum Shape {
    LowestBest,
    Flat,
    MiddleBest,
}

/// A cell by its swept values, each in the fewest digits that tell it from
/// the key's other levels in `summary`.
fn cell_name(summary: &Summary, c: &CellSummary) -> String {
    let shown = summary.shown();
    c.params
        .iter()
        .map(|(k, v)| format!("{k} = {}", shown[&(k.clone(), v.clone())]))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The claims at each combination of levels of `keys`, each one's cells as
/// if run alone (`Summary::at`); one the claims do not apply to says why.
pub fn claims_by(
    summary: &Summary,
    steps: u32,
    keys: &[String],
) -> anyhow::Result<Vec<(Vec<String>, Claims)>> {
    summary
        .levels(keys)?
        .into_iter()
        .map(|level| {
            let (claims, _) = paper_claims(&summary.at(keys, &level)?, steps)?;
            Ok((level, claims))
        })
        .collect()
}
