//! Sweep files → validated trials, each with a stable id and seed (MODEL.md §7).

mod diff;
pub use diff::lines as diff_lines;
mod expand;
mod file;
mod identity;
mod locate;
pub use identity::{decision_seed, xxh3};
mod pbt;
mod tune;
mod values;
pub use pbt::{Learned, Pbt, LEARNABLE};
pub use tune::{Objective, Tune};

pub use file::{InputError, MOST_FAIL_ABOVE};

use crate::model::params::{self, Params, Value, SPECS};
use crate::model::rng::trial_seed;
use crate::model::tiles::Layout;
use crate::model::Model;
use std::collections::HashMap;
use std::path::Path;

/// The longest run a sweep may ask for: step indices stay exact in f32.
pub const MAX_STEPS: i64 = 1 << 24;
/// The most trials a sweep may hold (a cluster's sweep is far smaller);
/// the memory its expansion takes is checked too.
pub const MAX_TRIALS: u64 = 1 << 32;
/// The most cells a sweep may hold: each keeps its parameters in memory.
pub const MAX_CELLS: u64 = 1 << 24;
/// The most learning-curve bins per trial: a batch holds its curves in memory.
pub const MAX_BINS: i64 = 1 << 16;
/// The longest sweep or group name.
pub const MAX_NAME: usize = 200;

/// Where a tuned key's values come from.
#[derive(Clone, Debug, PartialEq)]
pub enum Span {
    /// Drawn from `[low, high]`, evenly or (`log`) by equal ratios.
    Interval { low: f64, high: f64, log: bool },
    /// One of these values: a grid, or a choice.
    Values(Vec<Value>),
}

impl Span {
    /// Where `value` lies in the span, where that is near an edge: in the
    /// outer 5 % of an interval (on its own scale), or at either end of a
    /// grid of three numbers or more. None for a value well inside, or
    /// for values with no order (names, lists).
    pub fn edge(&self, value: &Value) -> Option<String> {
        let x = match value {
            Value::Real(x) => *x,
            Value::Int(i) => *i as f64,
            _ => return None,
        };
        match self {
            Span::Interval { low, high, log } => {
                let at = |v: f64| if *log { v.ln() } else { v };
                let share = (at(x) - at(*low)) / (at(*high) - at(*low));
                (!(0.05..=0.95).contains(&share)).then(|| {
                    format!(
                        "{} of [{}, {}]",
                        value,
                        params::real_text(*low),
                        params::real_text(*high)
                    )
                })
            }
            Span::Values(values) => {
                let mut numbers: Vec<f64> = values
                    .iter()
                    .filter_map(|v| match v {
                        Value::Real(x) => Some(*x),
                        Value::Int(i) => Some(*i as f64),
                        _ => None,
                    })
                    .collect();
                numbers.sort_by(f64::total_cmp);
                numbers.dedup();
                let ends = [numbers.first().copied(), numbers.last().copied()];
                (numbers.len() >= 3 && ends.contains(&Some(x)))
                    .then(|| format!("{value}, an end of its grid"))
            }
        }
    }
}

/// How a group makes its cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The Cartesian product of the listed values.
    Grid,
    /// `samples` points drawn from the given distributions.
    Random,
    /// A grid of conditions, each searched by successive halving over the
    /// configurations `[group.tune]` gives.
    Tune,
    /// A grid of conditions, in each of which a population trains
    /// (`[group.pbt]`).
    Pbt,
}

#[derive(Clone, Debug)]
pub struct Group {
    pub name: String,
    pub method: Method,
    pub replicates: u32,
    /// Whether the file names it a control group (`control = true`).
    pub control: bool,
    /// Whether its replicates draw paired noise (`paired = true`): the
    /// seed of replicate r is the same in every paired cell.
    pub paired: bool,
    /// Whether its trials record their feedback (`record_feedback = true`).
    pub records: bool,
    /// The keys this group sets, sorted (a tuned group's conditions and
    /// tuned keys).
    pub keys: Vec<String>,
    /// A tuned group's search, and the keys it tunes, sorted.
    pub tune: Option<(Tune, Vec<String>)>,
    /// A population-trained group's training (its learned keys in it).
    pub pbt: Option<Pbt>,
    /// Where each tuned key's configurations come from, by key: what a
    /// winner at the edge of its range is judged against.
    pub tuned_spans: Vec<(String, Span)>,
    /// The keys of the grid a random group's every sample runs at
    /// (`[group.cross]`), sorted; empty where it crosses none.
    pub cross: Vec<String>,
}

impl Group {
    /// The keys chosen inside each condition rather than swept across
    /// them: a tuned group's tuned keys, a population's learned ones.
    pub fn chosen_keys(&self) -> Vec<&str> {
        let tuned = self
            .tune
            .iter()
            .flat_map(|(_, keys)| keys.iter().map(String::as_str));
        let learned = self
            .pbt
            .iter()
            .flat_map(|p| p.learned.iter().map(|l| l.key.as_str()));
        tuned.chain(learned).collect()
    }
}

/// What a cell of a tuned group is: a configuration in a condition, whose
/// trials tune or measure the condition's winner afresh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tuned {
    /// The search's key: its condition's (and, past the first, its
    /// repeat's), what the ladder names it by.
    pub condition: u64,
    pub configuration: u32,
    pub role: Role,
    /// Which of the condition's searches (`search_repeats`) it belongs to.
    pub repeat: u32,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// A configuration's trials while tuning, stopped at a rung or run to the end.
    Tune,
    /// Fresh trials of a condition's winner: only these estimate its outcome.
    Final,
    /// A member of a condition's population (`[group.pbt]`).
    Member,
}

impl Role {
    /// The trials table's `role`.
    pub fn name(self) -> &'static str {
        match self {
            Role::Tune => "tune",
            Role::Final => "final",
            Role::Member => "member",
        }
    }
}

/// One point of parameter space: every parameter's value, in registry order.
#[derive(Clone, Debug)]
pub struct Cell {
    /// Where the cell stands in the sweep.
    pub id: u32,
    /// What the cell is (`identity`): the trials table's `cell`.
    pub key: u64,
    pub group: usize,
    pub values: Vec<Value>,
    pub params: Params,
    /// Where a tuned group's cell stands in its search.
    pub tuned: Option<Tuned>,
    /// A random group's cell's sample: the trials table's `sample` where a
    /// group crosses a grid.
    pub sample: Option<u32>,
}

impl Cell {
    /// Whether the cell is a tuned group's (a configuration's tuning or
    /// final trials), which its search runs, rather than a population's.
    pub fn searched(&self, groups: &[Group]) -> bool {
        self.tuned.is_some() && groups[self.group].tune.is_some()
    }

    /// Where a population member's cell stands: its condition and index.
    pub fn member(&self) -> Option<Tuned> {
        self.tuned.filter(|t| t.role == Role::Member)
    }

    pub fn layout(&self) -> Layout {
        Layout::new(&self.params.tile_resolutions, self.params.tilings)
    }
}

/// One trial: a cell, a replicate, and the seed its randomness is keyed by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trial {
    /// What the trial is (`identity`), whatever else the sweep holds.
    pub trial_id: u64,
    /// The index of its cell in `Sweep::cells`.
    pub cell: u32,
    pub replicate: u32,
    pub seed: u64,
    /// What the trial is dealt to a shard by: its id, or a tuned trial's
    /// condition's place among the sweep's conditions, so that each
    /// condition is tuned inside one shard and the shards share them evenly.
    pub deal: u64,
}

/// A cell's trials: its group's replicates, or a tuned cell's tuning or
/// final replicates.
fn replicates(groups: &[Group], cell: &Cell) -> u32 {
    let group = &groups[cell.group];
    match (cell.tuned, &group.tune, &group.pbt) {
        (Some(t), Some((tune, _)), _) if t.role == Role::Final => tune.final_replicates,
        (Some(_), Some((tune, _)), _) => tune.replicates,
        (Some(t), _, Some(pbt)) if t.role == Role::Final => pbt.final_replicates,
        _ => group.replicates,
    }
}

/// A tuned group's search in figures, for `plan` and `run`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tuning {
    /// Its searches: conditions × `search_repeats`.
    pub conditions: usize,
    pub repeats: u32,
    pub configurations: usize,
    /// Trial-steps its ladders run, and its winners' finals.
    pub ladder: u64,
    pub finals: u64,
    /// Trial-steps of every configuration's tuning trials run to the end.
    pub full: u64,
}

/// A validated, expanded sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub name: String,
    pub seed: u64,
    pub steps: u32,
    pub bin_steps: u32,
    /// The final error above which a trial that ran all its steps fails
    /// (`fail_above`); `None`: the still arm's (model/failure.rs).
    pub fail_above: Option<f64>,
    /// The sweep file's text, kept with the results.
    pub source: String,
    /// Where the text came from (the file's path), for messages.
    pub origin: String,
    pub groups: Vec<Group>,
    pub cells: Vec<Cell>,
    pub trials: Vec<Trial>,
}

impl Sweep {
    /// The same sweep with only the cells `keep` keeps, and their trials
    /// (for figures about part of it, such as `plan`'s memory per rule).
    pub fn only(&self, keep: impl Fn(&Cell) -> bool) -> Sweep {
        let mut index = vec![None; self.cells.len()];
        let mut cells = Vec::new();
        for (i, c) in self.cells.iter().enumerate() {
            if keep(c) {
                index[i] = Some(cells.len() as u32);
                cells.push(c.clone());
            }
        }
        let trials = self
            .trials
            .iter()
            .filter_map(|t| index[t.cell as usize].map(|cell| Trial { cell, ..*t }))
            .collect();
        Sweep {
            cells,
            trials,
            ..self.clone()
        }
    }

    /// The parameters whose value differs between cells, in registry order.
    pub fn varying(&self) -> Vec<&'static str> {
        SPECS
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                let first = self.cells.first().map(|c| &c.values[*i]);
                self.cells.iter().any(|c| Some(&c.values[*i]) != first)
            })
            .map(|(_, s)| s.name)
            .collect()
    }

    /// Reads, validates and expands a sweep file.
    pub fn load(path: &Path) -> Result<Sweep, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            InputError::in_origin(path.display(), format!("cannot read the sweep file: {e}"))
        })?;
        Sweep::parse(&text, &path.display().to_string())
    }

    /// Validates and expands sweep text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Sweep, InputError> {
        let raw = file::parse(text, origin)?;
        let (groups, cells) = expand::cells(&raw, text, origin)?;
        let total = cells.iter().map(|c| replicates(&groups, c) as usize).sum();
        let mut trials = Vec::with_capacity(total);
        for cell in &cells {
            let group: &Group = &groups[cell.group];
            for replicate in 0..replicates(&groups, cell) {
                let trial_id = identity::trial_id(cell.key, replicate);
                // MODEL.md §7: a paired trial's seed is its replicate's; a
                // tuning trial's is always its replicate's, from pairs of
                // its own (docs/TUNING.md).
                let repeat = cell.tuned.map_or(0, |t| t.repeat);
                let drawn_as = match (cell.tuned.map(|t| t.role), group.paired) {
                    (Some(Role::Tune), _) => identity::tune_pair_id(replicate, repeat),
                    // Every member is replicate 0: a paired member draws
                    // its member index's pair, so each keeps noise of its own.
                    (Some(Role::Member), true) => {
                        let member = cell.tuned.map_or(0, |t| t.configuration);
                        identity::pair_id(member, repeat)
                    }
                    (_, true) => identity::pair_id(replicate, repeat),
                    (_, false) => trial_id,
                };
                trials.push(Trial {
                    trial_id,
                    cell: cell.id,
                    replicate,
                    seed: trial_seed(raw.seed, drawn_as),
                    // A tuned condition is dealt whole, by its key, which
                    // growth leaves where it is (docs/MODEL-CHOICES.md).
                    deal: cell.tuned.map_or(trial_id, |t| t.condition),
                });
            }
        }
        let mut ids: Vec<u64> = trials.iter().map(|t| t.trial_id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            let twins: Vec<&Trial> = trials.iter().filter(|t| t.trial_id == w[0]).collect();
            let name = |t: &Trial| &groups[cells[t.cell as usize].group].name;
            return Err(InputError::in_origin(origin, format!(
                "a trial of group `{}` and one of group `{}` have the same id (a hash collision, which for a million trials happens about once in 4·10⁷ sweeps); rename either group",
                name(twins[0]),
                name(twins[1])
            )));
        }
        Ok(Sweep {
            name: raw.name,
            seed: raw.seed,
            steps: raw.steps,
            bin_steps: raw.bin_steps,
            fail_above: raw.fail_above,
            source: text.to_string(),
            origin: origin.to_string(),
            groups,
            cells,
            trials,
        })
    }

    /// The trials a whole run writes: every trial, but of a tuned group's
    /// final cells only its conditions' winners'.
    pub fn planned(&self) -> usize {
        self.planned_in(|_| true)
    }

    /// `planned` of the trials that `holds` (a shard's).
    pub fn planned_in(&self, holds: impl Fn(&Trial) -> bool) -> usize {
        let mut finals: HashMap<u64, usize> = HashMap::new();
        let mut n = 0;
        for t in self.trials.iter().filter(|t| holds(t)) {
            match self.cells[t.cell as usize].tuned {
                Some(Tuned {
                    role: Role::Final,
                    condition,
                    configuration,
                    ..
                }) => {
                    // One configuration's finals stand for the winner's.
                    if configuration == 0 {
                        *finals.entry(condition).or_default() += 1;
                    }
                }
                _ => n += 1,
            }
        }
        n + finals.values().sum::<usize>()
    }

    /// The trial-steps a whole run takes: each trial's steps, but a tuned
    /// group's the steps its ladder runs and its winners' finals.
    pub fn planned_steps(&self) -> u64 {
        let tuned: u64 = (0..self.groups.len())
            .filter_map(|g| self.tuning(g))
            .map(|t| t.ladder + t.finals)
            .sum();
        let plain = self
            .trials
            .iter()
            .filter(|t| !self.cells[t.cell as usize].searched(&self.groups))
            .count() as u64;
        plain * u64::from(self.steps) + tuned
    }

    /// Group `g`'s search, if it tunes, in figures.
    pub fn tuning(&self, g: usize) -> Option<Tuning> {
        let (tune, _) = self.groups[g].tune.as_ref()?;
        let cells = self
            .cells
            .iter()
            .filter(|c| c.group == g && c.tuned.is_some_and(|t| t.role == Role::Tune));
        let configurations = cells
            .clone()
            .map(|c| c.tuned.map_or(0, |t| t.configuration) + 1)
            .max()
            .unwrap_or(0) as usize;
        let conditions = cells.count() / configurations.max(1);
        let steps = u64::from(self.steps);
        let n = conditions as u64;
        Some(Tuning {
            conditions,
            repeats: tune.search_repeats,
            configurations,
            ladder: n * tune.ladder_steps(configurations),
            finals: n * u64::from(tune.final_replicates) * steps,
            full: n * configurations as u64 * u64::from(tune.replicates) * steps,
        })
    }

    /// The model of one of the sweep's trials; this records its calibration run.
    #[inline(always)]
    pub fn model(&self, trial: &Trial) -> Model {
        let cell = &self.cells[trial.cell as usize];
        Model {
            records: self.groups[cell.group].records,
            ..Model::new(&cell.params, trial.seed)
        }
    }

    /// Whether any trial of the sweep records its feedback.
    pub fn records(&self) -> bool {
        self.groups.iter().any(|g| g.records)
    }

    /// Total trial-steps of the sweep.
    pub fn trial_steps(&self) -> u64 {
        self.trials.len() as u64 * u64::from(self.steps)
    }

    /// Curve bins per trial.
    pub fn bins(&self) -> u32 {
        self.steps.div_ceil(self.bin_steps)
    }

    /// What every trial of the sweep shares, as a checksum kept with its
    /// results: name, seed, steps and bins. A sweep that grows keeps it.
    pub fn id(&self) -> String {
        let text = format!(
            "sweep\0{}\0seed={}\0steps={}\0bin_steps={}\0",
            self.name, self.seed, self.steps, self.bin_steps
        );
        xxh3(text.as_bytes())
    }

    /// Whether `other` runs exactly the trials of this sweep, each with the
    /// same seed and parameters (its text may differ: comments, order).
    pub fn same_trials(&self, other: &Sweep) -> bool {
        self.id() == other.id() && self.trials.len() == other.trials.len() && {
            let theirs = other.by_id();
            self.trials.iter().all(|t| {
                theirs.get(&t.trial_id).is_some_and(|u| {
                    self.cells[t.cell as usize].values == other.cells[u.cell as usize].values
                        && t.seed == u.seed
                })
            })
        }
    }

    /// Refuses `grown` if a tuned group that has written trials searches
    /// otherwise there (only `final_replicates` may change), or a
    /// population-trained one trains otherwise, or if its
    /// trials table's columns would differ from the written one's (tuning or
    /// crossing, or a population, added or taken away).
    fn check_tuning_kept(
        &self,
        grown: &Sweep,
        written: &std::collections::HashSet<u64>,
    ) -> Result<(), InputError> {
        let wrote = |g: usize| {
            self.trials
                .iter()
                .any(|t| self.cells[t.cell as usize].group == g && written.contains(&t.trial_id))
        };
        let fail = |why: String| {
            Err(InputError::new(format!(
                "{} {why}. What differs:\n{}",
                grown.origin,
                diff_lines(&self.source, &grown.source).join("\n")
            )))
        };
        for (g, group) in self.groups.iter().enumerate() {
            if let Some(pbt) = &group.pbt {
                let theirs = grown.groups.iter().find(|o| o.name == group.name);
                let same = theirs
                    .and_then(|o| o.pbt.as_ref())
                    .is_some_and(|p| p.decides() == pbt.decides());
                if !same && wrote(g) {
                    return fail(format!("changes the training of population-trained group `{}`, which has written trials; its [group.pbt] may not change (its conditions may grow), so run the changed training into another --out", group.name));
                }
            }
            let Some((tune, keys)) = &group.tune else {
                continue;
            };
            let theirs = grown.groups.iter().find(|o| o.name == group.name);
            let same = theirs
                .and_then(|o| o.tune.as_ref())
                .is_some_and(|(t, k)| t.decides() == tune.decides() && k == keys);
            if !same && wrote(g) {
                return fail(format!("changes the search of tuned group `{}`, which has written trials; a tuned group may only change its `final_replicates` (its conditions may grow), so run the changed search into another --out", group.name));
            }
        }
        let (ours, theirs) = (self.optional_columns(), grown.optional_columns());
        if ours != theirs && !written.is_empty() {
            let named = |c: &[&str]| match c {
                [] => "none of them".to_string(),
                c => c
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
            };
            return fail(format!("would change the trials table's optional columns, which a group that tunes or trains a population adds (`role`, `configuration`), one whose search repeats (`search_repeat`) and one that crosses a grid (`sample`): the directory's has {}, this sweep's would have {}; run it into another --out", named(&ours), named(&theirs)));
        }
        Ok(())
    }

    /// The trials table's columns that only some sweeps have: `role` and
    /// `configuration` where a group tunes, `search_repeat` where a search
    /// repeats, `sample` where one crosses.
    pub fn optional_columns(&self) -> Vec<&'static str> {
        let mut columns = Vec::new();
        if self
            .groups
            .iter()
            .any(|g| g.tune.is_some() || g.pbt.is_some())
        {
            columns.extend(["role", "configuration"]);
        }
        if self
            .groups
            .iter()
            .any(|g| g.tune.as_ref().is_some_and(|(t, _)| t.search_repeats > 1))
        {
            columns.push("search_repeat");
        }
        if self.groups.iter().any(|g| !g.cross.is_empty()) {
            columns.push("sample");
        }
        columns
    }

    /// Whether a group of the sweep trains populations (`[group.pbt]`).
    pub fn trains_populations(&self) -> bool {
        self.groups.iter().any(|g| g.pbt.is_some())
    }

    /// The final error above which a trial of `cell` that ran all its
    /// steps fails: `fail_above`, or else the still arm's.
    pub fn fail_above(&self, cell: &Cell) -> f64 {
        self.fail_above
            .unwrap_or_else(|| crate::model::failure::still_arm(&cell.params, self.steps))
    }

    /// `fail_above` as the file gives it, or what stands in where it is
    /// left out.
    pub fn fail_above_said(&self) -> String {
        self.fail_above
            .map_or("the still arm's error".to_string(), |x| x.to_string())
    }

    /// What fails a trial of this sweep, in words: its final error above
    /// `fail_above` or the still arm's (a range where cells' tasks differ),
    /// or a collapse.
    pub fn failure_rule(&self) -> String {
        let above = match self.fail_above {
            Some(x) => format!("fail_above = {x} rad"),
            None => {
                let errors = self.cells.iter().map(|c| self.fail_above(c));
                let (lo, hi) = errors.fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
                    (lo.min(x), hi.max(x))
                });
                match hi - lo < 5e-4 {
                    true => format!("the still arm's {lo:.3} rad"),
                    false => format!("the still arm's {lo:.3}–{hi:.3} rad (by task)"),
                }
            }
        };
        crate::model::failure::rule(&above)
    }

    /// The trials by id.
    pub fn by_id(&self) -> std::collections::HashMap<u64, &Trial> {
        self.trials.iter().map(|t| (t.trial_id, t)).collect()
    }

    /// Refuses `grown` in place of this sweep (the one a directory was run
    /// with) if it would change or drop any of the trials already written
    /// (`written`, by id), with what differs between the two files. Trials
    /// not yet written may come and go: a sweep grown by mistake can be
    /// taken back.
    pub fn check_grows_into(
        &self,
        grown: &Sweep,
        written: &std::collections::HashSet<u64>,
    ) -> Result<(), InputError> {
        let theirs = grown.by_id();
        let ours: Vec<&Trial> = self
            .trials
            .iter()
            .filter(|t| written.contains(&t.trial_id))
            .collect();
        if self.fail_above != grown.fail_above && !ours.is_empty() {
            return Err(InputError::new(format!(
                "{} changes `fail_above` from {} to {}, but the {} trials already written were judged by the first (their `failed` column); set it back, or read the results with --fail-above",
                grown.origin,
                self.fail_above_said(),
                grown.fail_above_said(),
                ours.len()
            )).key("fail_above"));
        }
        let (mut changed, mut dropped) = (0usize, 0usize);
        if self.id() == grown.id() {
            for t in &ours {
                match theirs.get(&t.trial_id) {
                    None => dropped += 1,
                    Some(u)
                        if self.cells[t.cell as usize].values
                            != grown.cells[u.cell as usize].values
                            || t.seed != u.seed =>
                    {
                        changed += 1
                    }
                    Some(_) => {}
                }
            }
        } else {
            changed = ours.len();
        }
        if changed + dropped == 0 {
            return self.check_tuning_kept(grown, written);
        }
        let mut effect = Vec::new();
        if changed > 0 {
            effect.push(format!("change {changed}"));
        }
        if dropped > 0 {
            effect.push(format!("drop {dropped}"));
        }
        let mut differs = diff_lines(&self.source, &grown.source);
        if diff::unnamed_groups(&self.source) || diff::unnamed_groups(&grown.source) {
            differs.push("  (a group without a `name` is called group<N> after its place in the file: name every group, as `name = \"group1\"` for the first, to add groups before it)".into());
        }
        Err(InputError::new(format!(
            "{} would {} of the {} trials already written; a sweep may only grow (more replicates, values, samples or groups). What differs:\n{}",
            grown.origin,
            effect.join(" and "),
            ours.len(),
            differs.join("\n")
        )))
    }
}
