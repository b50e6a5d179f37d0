//! Population-based training inside every condition of the
//! population-trained groups (docs/PBT.md). A population's members train
//! in lockstep, resident in one batch; at every decision the live members
//! are ranked by their objective over the last interval, and each of the
//! bottom quantile takes the learned state of a top member, drawn, and goes
//! on with that member's settings perturbed. A population is written whole
//! with its decisions once its members end, so an interrupted one trains
//! again from its start and decides the same.

use super::tune::{by_objective, window_mean};
use super::Writer;
use crate::backend::{Backend, Exploit, TrialOutcome};
use crate::model::params::{Params, Value};
use crate::output::manifest::{Copied, Decision, Lineage, Rung, Trained};
use crate::sweep::{decision_seed, Objective, Pbt, Role, Sweep, Trial};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeSet, HashMap, HashSet};
use std::sync::atomic::{AtomicBool, Ordering};

/// One condition's population.
struct Population<'a> {
    group: &'a str,
    key: u64,
    pbt: &'a Pbt,
    /// Its members' trials, by member index, and its final trials.
    members: Vec<Trial>,
    finals: Vec<Trial>,
    /// Whether its members, decisions and outcome are all written.
    trained: bool,
}

impl Population<'_> {
    fn hex(&self) -> String {
        Rung::condition_of(self.key)
    }
}

/// The share's populations, in (group, condition) order, each marked
/// trained where its members, decisions and outcome are all written. The
/// decisions and outcome kept for one that trains again are dropped: it
/// makes them anew.
fn populations<'a>(sweep: &'a Sweep, trials: &[Trial], writer: &mut Writer) -> Vec<Population<'a>> {
    let mut by_key: HashMap<u64, Population<'a>> = HashMap::new();
    for t in trials {
        let cell = &sweep.cells[t.cell as usize];
        let tuned = cell.tuned.expect("a population's trial");
        let group = &sweep.groups[cell.group];
        let p = by_key.entry(tuned.condition).or_insert_with(|| Population {
            group: &group.name,
            key: tuned.condition,
            pbt: group.pbt.as_ref().expect("a population-trained group"),
            members: Vec::new(),
            finals: Vec::new(),
            trained: false,
        });
        match tuned.role {
            Role::Member => p.members.push(*t),
            _ => p.finals.push(*t),
        }
    }
    let written = writer.manifest.written();
    let mut all: Vec<Population> = by_key.into_values().collect();
    all.sort_by_key(|p| (p.group.to_string(), p.key));
    for p in &mut all {
        let member = |t: &Trial| sweep.cells[t.cell as usize].tuned.map(|m| m.configuration);
        p.members.sort_by_key(member);
        let (group, hex) = (p.group, p.hex());
        let ours = |g: &str, c: &str| g == group && c == hex;
        let manifest = &mut *writer.manifest;
        let decided = manifest
            .pbt
            .iter()
            .filter(|d| ours(&d.group, &d.condition))
            .count();
        p.trained = decided == p.pbt.decisions(sweep.steps).len()
            && manifest
                .trained
                .iter()
                .any(|t| ours(&t.group, &t.condition))
            && p.members.iter().all(|t| written.contains(&t.trial_id));
        if !p.trained {
            manifest.pbt.retain(|d| !ours(&d.group, &d.condition));
            manifest.trained.retain(|t| !ours(&t.group, &t.condition));
        }
    }
    all
}

/// Trains the share's populations, each to its end, writing each batch's
/// members with their decisions and outcome, then runs each population's
/// finals on its best member's schedule, until `stop` is set (a batch
/// stopped part way writes nothing, and runs again on resume).
pub(super) fn train(
    sweep: &Sweep,
    backend: &dyn Backend,
    trials: &[Trial],
    batch: usize,
    writer: &mut Writer,
    progress: &(dyn Fn(u64) + Sync),
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let populations = populations(sweep, trials, writer);
    let untrained: Vec<&Population> = populations.iter().filter(|p| !p.trained).collect();
    for chunk in batches(sweep, &untrained, batch) {
        if stop.load(Ordering::SeqCst) {
            return Ok(());
        }
        let ran = std::time::Instant::now();
        let Some((outcomes, decisions)) = run_batch(sweep, backend, &chunk, progress, stop)? else {
            return Ok(());
        };
        let members: Vec<Trial> = chunk.iter().flat_map(|p| p.members.clone()).collect();
        let mut offset = 0;
        for p in &chunk {
            let n = p.members.len();
            writer
                .manifest
                .trained
                .push(outcome(p, &outcomes[offset..offset + n]));
            offset += n;
        }
        writer.manifest.pbt.extend(decisions);
        write_new(writer, &members, outcomes, ran)?;
    }
    for p in &populations {
        let written = writer.manifest.written();
        let todo: Vec<Trial> = p
            .finals
            .iter()
            .filter(|t| !written.contains(&t.trial_id))
            .copied()
            .collect();
        if todo.is_empty() || stop.load(Ordering::SeqCst) {
            continue;
        }
        let ran = std::time::Instant::now();
        let outcomes = replay(sweep, backend, p, &todo, writer, progress)?;
        write_new(writer, &todo, outcomes, ran)?;
    }
    Ok(())
}

/// Writes those of `trials` not yet written, with their outcomes (and the
/// manifest, with whatever it was given since the last write).
fn write_new(
    writer: &mut Writer,
    trials: &[Trial],
    outcomes: Vec<TrialOutcome>,
    ran: std::time::Instant,
) -> anyhow::Result<()> {
    let written = writer.manifest.written();
    let (trials, outcomes): (Vec<Trial>, Vec<TrialOutcome>) = trials
        .iter()
        .copied()
        .zip(outcomes)
        .filter(|(t, _)| !written.contains(&t.trial_id))
        .unzip();
    match trials.is_empty() {
        true => writer.save(),
        false => writer.write(&trials, &outcomes, ran.elapsed()),
    }
}

/// A trained population's outcome: each member's final error and the best
/// (the lowest; ties to the lower index), whose schedule its finals replay.
fn outcome(p: &Population, outcomes: &[TrialOutcome]) -> Trained {
    let errors: Vec<Option<f64>> = outcomes
        .iter()
        .map(|o| o.final_error.filter(|_| !o.diverged))
        .collect();
    let best = (0..errors.len())
        .filter_map(|m| Some((errors[m]?, m as u32)))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        .map_or(0, |(_, m)| m);
    Trained {
        group: p.group.to_string(),
        condition: p.hex(),
        best,
        errors,
    }
}

/// Population `p`'s best member's whole schedule, from the decisions and
/// outcome the manifest keeps, replayed from step 0 on its final trials
/// `todo`: fresh seeds, no copies, the settings changed at each decision.
fn replay(
    sweep: &Sweep,
    backend: &dyn Backend,
    p: &Population,
    todo: &[Trial],
    writer: &Writer,
    progress: &(dyn Fn(u64) + Sync),
) -> anyhow::Result<Vec<TrialOutcome>> {
    let hex = p.hex();
    let manifest = &*writer.manifest;
    let mut decisions: Vec<&Decision> = manifest
        .pbt
        .iter()
        .filter(|d| d.group == p.group && d.condition == hex)
        .collect();
    decisions.sort_by_key(|d| d.steps);
    let trained = manifest
        .trained
        .iter()
        .find(|t| t.group == p.group && t.condition == hex)
        .expect("a trained population's outcome");
    let first = p
        .members
        .iter()
        .map(|t| p.pbt.learned_values(&sweep.cells[t.cell as usize].values))
        .collect();
    let schedule = Lineage::of(&decisions, first).schedule(trained.best, sweep.steps);
    let mut values = sweep.cells[todo[0].cell as usize].values.clone();
    let mut resident = backend.start(sweep, todo)?;
    for stretch in schedule {
        resident.advance(stretch.from, progress)?;
        for (l, v) in p.pbt.learned.iter().zip(&stretch.values) {
            values[l.index] = Value::Real(*v);
        }
        let params = Params::from_values(&values);
        let retuned: Vec<Exploit> = (0..todo.len())
            .map(|to| Exploit {
                to,
                from: None,
                params: params.clone(),
            })
            .collect();
        resident.exploit(&retuned)?;
    }
    resident.advance(sweep.steps, progress)?;
    resident.finish()
}

/// Populations packed into batches of at most `batch` trials (a
/// population larger than that alone), one tile layout each: a population
/// is never split.
fn batches<'p, 'a>(
    sweep: &Sweep,
    populations: &[&'p Population<'a>],
    batch: usize,
) -> Vec<Vec<&'p Population<'a>>> {
    let layout = |p: &Population| sweep.cells[p.members[0].cell as usize].layout();
    let mut by_layout: Vec<(crate::model::tiles::Layout, Vec<&Population>)> = Vec::new();
    for &p in populations {
        match by_layout.iter_mut().find(|(l, _)| *l == layout(p)) {
            Some((_, ps)) => ps.push(p),
            None => by_layout.push((layout(p), vec![p])),
        }
    }
    let mut out: Vec<Vec<&Population>> = Vec::new();
    for (_, ps) in by_layout {
        let (mut current, mut size): (Vec<&Population>, usize) = (Vec::new(), 0);
        for p in ps {
            if !current.is_empty() && size + p.members.len() > batch {
                out.push(std::mem::take(&mut current));
                size = 0;
            }
            size += p.members.len();
            current.push(p);
        }
        out.push(current);
    }
    out
}

/// One batch of populations trained to the end: each member's outcome, in
/// the batch's order, and every decision; `None` if `stop` was set between
/// two decisions.
fn run_batch(
    sweep: &Sweep,
    backend: &dyn Backend,
    chunk: &[&Population],
    progress: &(dyn Fn(u64) + Sync),
    stop: &AtomicBool,
) -> anyhow::Result<Option<(Vec<TrialOutcome>, Vec<Decision>)>> {
    let trials: Vec<Trial> = chunk.iter().flat_map(|p| p.members.clone()).collect();
    let mut values: Vec<Vec<Value>> = trials
        .iter()
        .map(|t| sweep.cells[t.cell as usize].values.clone())
        .collect();
    let mut resident = backend.start(sweep, &trials)?;
    let steps: BTreeSet<u32> = chunk
        .iter()
        .flat_map(|p| p.pbt.decisions(sweep.steps))
        .collect();
    let mut decisions = Vec::new();
    for at in steps {
        if stop.load(Ordering::SeqCst) {
            return Ok(None);
        }
        resident.advance(at, progress)?;
        let so_far = resident.so_far()?;
        let mut exploits = Vec::new();
        let mut offset = 0;
        for p in chunk {
            let n = p.members.len();
            if p.pbt.decisions(sweep.steps).contains(&at) {
                let range = offset..offset + n;
                let d = decide(sweep, p, at, &so_far[range.clone()], &mut values[range]);
                exploits.extend(d.copies.iter().map(|c| Exploit {
                    to: offset + c.member as usize,
                    from: Some(offset + c.parent as usize),
                    params: Params::from_values(&values[offset + c.member as usize]),
                }));
                decisions.push(d);
            }
            offset += n;
        }
        resident.exploit(&exploits)?;
    }
    resident.advance(sweep.steps, progress)?;
    Ok(Some((resident.finish()?, decisions)))
}

/// Population `p`'s decision at step `at`, from its members' outcomes so
/// far; `values` (its members' settings) are updated for those replaced.
fn decide(
    sweep: &Sweep,
    p: &Population,
    at: u32,
    so_far: &[TrialOutcome],
    values: &mut [Vec<Value>],
) -> Decision {
    let pbt = p.pbt;
    let from = at - pbt.interval;
    let mut ranked: Vec<(u32, Option<f64>)> = so_far
        .iter()
        .enumerate()
        .filter(|(_, o)| !o.diverged)
        .map(|(m, o)| (m as u32, objective(pbt, o, from, at)))
        .collect();
    ranked.sort_by(|a, b| by_objective(pbt.maximise, a.1, b.1).then(a.0.cmp(&b.0)));
    // The bottom and the top never meet.
    let k = pbt.replaced().min(ranked.len() / 2);
    let seed = decision_seed(sweep.seed, p.group, p.key, at);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let top: Vec<u32> = ranked[..k].iter().map(|r| r.0).collect();
    let mut copies = Vec::new();
    for &(member, _) in ranked[ranked.len() - k..].iter().rev() {
        let parent = top[rng.random_range(0..k)];
        let theirs = values[parent as usize].clone();
        let mut mine = theirs.clone();
        for l in &pbt.learned {
            mine[l.index] = pbt.explore(l, &theirs[l.index], &mut rng);
        }
        // A value perturbed onto an open bound of its key's range keeps
        // its parent's settings instead.
        if Params::from_values(&mine).validate().is_err() {
            mine = theirs;
        }
        copies.push(Copied {
            member,
            parent,
            values: pbt.learned_values(&mine),
        });
        values[member as usize] = mine;
    }
    Decision {
        group: p.group.to_string(),
        condition: p.hex(),
        steps: at,
        ranked,
        copies,
    }
}

/// A member's objective over the interval (`from`, `at`]: its curve
/// column's mean over the interval's bins, each weighted by its steps.
fn objective(pbt: &Pbt, o: &TrialOutcome, from: u32, at: u32) -> Option<f64> {
    let column = match pbt.objective {
        Objective::FinalError => super::tune::TRACKING_ERROR,
        Objective::Column(c) => c,
    };
    let mean = window_mean(o, column, from, at);
    (!mean.is_nan()).then_some(mean)
}

/// The trial-steps the share's population trials still take: every
/// member of a population not all written, and every final not written.
pub(super) fn training_steps(sweep: &Sweep, trials: &[Trial], written: &HashSet<u64>) -> u64 {
    let mut left: HashMap<u64, (u64, bool)> = HashMap::new();
    let mut finals = 0;
    for t in trials {
        let cell = &sweep.cells[t.cell as usize];
        match cell.member() {
            Some(m) => {
                let entry = left.entry(m.condition).or_insert((0, true));
                entry.0 += 1;
                entry.1 &= written.contains(&t.trial_id);
            }
            None => finals += u64::from(!written.contains(&t.trial_id)),
        }
    }
    let members: u64 = left
        .values()
        .filter(|(_, done)| !done)
        .map(|(n, _)| n)
        .sum();
    (members + finals) * u64::from(sweep.steps)
}
