//! The maximum-likelihood trainer of a log under each nested model, found
//! by coordinate ascent: the discrete shape (d, j, k, ε) scanned with the
//! rest held, the continuous parameters then fitted at the best shape.

use super::evidence::{improvements, Evidence, Shape};
use super::optimize::{golden, logistic};
use super::signs;
use super::timing::{self, Free, Timing};
use crate::model::params::{MAX_HORIZON, MAX_LATENESS};
use crate::output::feedback::TrialLog;
use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

/// Which families of TRAINERS.md a model adds to §5's P(feedback) and
/// P(correct).
#[derive(Clone, Copy, Debug)]
pub struct Family {
    /// d and j (§A).
    pub late: bool,
    /// k, ε and τ (§A, §E).
    pub judges: bool,
    pub attends: bool,
    pub tires: bool,
}

impl Family {
    pub fn free(self) -> Free {
        Free {
            attends: self.attends,
            tires: self.tires,
        }
    }
}

/// The nested models, each the last with one family more, and the
/// parameters it adds (their names: `MODEL_NAMES`).
pub const MODELS: [(Family, &[&str]); 5] = [
    (
        Family {
            late: false,
            judges: false,
            attends: false,
            tires: false,
        },
        &["p_feedback", "p_correct"],
    ),
    (
        Family {
            late: true,
            judges: false,
            attends: false,
            tires: false,
        },
        &["feedback_delay", "delay_jitter"],
    ),
    (
        Family {
            late: true,
            judges: true,
            attends: false,
            tires: false,
        },
        &["trainer_horizon", "perception_threshold", "trainer_noise"],
    ),
    (
        Family {
            late: true,
            judges: true,
            attends: true,
            tires: false,
        },
        &["attention_on", "attention_off"],
    ),
    (
        Family {
            late: true,
            judges: true,
            attends: true,
            tires: true,
        },
        &["feedback_half_life"],
    ),
];

/// A fitted trainer.
#[derive(Clone, Debug)]
pub struct Estimate {
    pub shape: Shape,
    pub correct: f64,
    pub noise: f64,
    pub timing: Timing,
    pub signs_ll: f64,
    pub timing_ll: f64,
}

impl Estimate {
    pub fn ll(&self) -> f64 {
        self.signs_ll + self.timing_ll
    }
}

/// A person's logs, with each horizon's improvements made once (a person
/// is fitted on one thread).
pub struct Person<'a> {
    pub logs: &'a [&'a TrialLog],
    deltas: RefCell<HashMap<u32, Rc<Vec<Vec<f32>>>>>,
}

impl<'a> Person<'a> {
    pub fn new(logs: &'a [&'a TrialLog]) -> Person<'a> {
        Person {
            logs,
            deltas: Default::default(),
        }
    }

    pub fn deltas(&self, horizon: u32) -> Rc<Vec<Vec<f32>>> {
        self.deltas
            .borrow_mut()
            .entry(horizon)
            .or_insert_with(|| {
                Rc::new(self.logs.iter().map(|l| improvements(l, horizon)).collect())
            })
            .clone()
    }

    /// The evidence under `shape`; `None` where it cannot have given the log.
    pub fn evidence(&self, shape: Shape) -> Option<Vec<Evidence>> {
        let deltas = self.deltas(shape.horizon);
        self.logs
            .iter()
            .zip(deltas.iter())
            .map(|(l, d)| Evidence::new(l, d, shape))
            .collect()
    }

    pub fn events(&self) -> usize {
        self.logs.iter().map(|l| l.events.len()).sum()
    }

    pub fn steps(&self) -> usize {
        self.logs.iter().map(|l| l.steps()).sum()
    }

    /// The largest threshold that leaves every event of the logs an origin
    /// the trainer could see under `shape`: min over events of the largest
    /// |Δ| of its origins (where the trainer is never late, the estimate).
    pub fn most_threshold(&self, shape: Shape) -> f32 {
        let deltas = self.deltas(shape.horizon);
        let (d, j) = (shape.delay as usize, shape.jitter as usize);
        let mut most = f32::INFINITY;
        for (log, delta) in self.logs.iter().zip(deltas.iter()) {
            for e in &log.events {
                let Some(hi) = (e.step as usize).checked_sub(d) else {
                    return 0.0;
                };
                let seen = delta[hi.saturating_sub(j)..=hi]
                    .iter()
                    .map(|x| x.abs())
                    .fold(0.0, f32::max);
                most = most.min(seen);
            }
        }
        most
    }

    /// The thresholds a scan tries under `shape`: 0, the quantiles of |Δ|
    /// up to its median, and every distinct |Δ| of the 64 just below the
    /// largest threshold the events allow, and that one itself.
    fn thresholds(&self, shape: Shape) -> Vec<f32> {
        let most = self.most_threshold(shape);
        let mut all: Vec<f32> = self
            .deltas(shape.horizon)
            .iter()
            .flatten()
            .map(|d| d.abs())
            .collect();
        all.sort_by(f32::total_cmp);
        let mut grid: Vec<f32> = (0..=100).map(|i| all[(all.len() - 1) * i / 200]).collect();
        let below = all.partition_point(|&x| x < most);
        grid.extend(&all[below.saturating_sub(64)..below]);
        grid.push(0.0);
        grid.push(most.min(all[all.len() - 1]));
        grid.retain(|&x| x <= most);
        grid.sort_by(f32::total_cmp);
        grid.dedup();
        grid
    }

    /// `shape` with its threshold lowered, where need be, to the largest
    /// its events allow.
    pub fn feasible(&self, shape: Shape) -> Shape {
        Shape {
            threshold: shape.threshold.min(self.most_threshold(shape)),
            ..shape
        }
    }
}

/// The log-likelihood at `shape` with c and P(feedback) refitted and the
/// rest as `at` has them.
pub fn quick(person: &Person, shape: Shape, at: &Estimate, family: Family) -> Option<f64> {
    let ev = person.evidence(shape)?;
    let xs = signs::beliefs(&ev, at.noise);
    let s = signs::log_likelihood(&xs, signs::best_correct(&xs));
    let free = family.free();
    if !(free.attends || free.tires) {
        return Some(s + timing::best(&ev, at.timing, free).1);
    }
    let with_p = |z: f64| {
        let mut x = at.timing;
        x[0] = logistic(z);
        timing::log_likelihood(&ev, &x, free)
    };
    Some(s + with_p(golden(with_p, -14.0, 14.0, 40)))
}

/// Every continuous parameter of `family` fitted at `shape`, from `from`.
pub fn continuous(
    person: &Person,
    shape: Shape,
    from: &Estimate,
    family: Family,
) -> Option<Estimate> {
    let ev = person.evidence(shape)?;
    let (correct, noise, signs_ll) = signs::best(&ev, family.judges, None);
    let (timing, timing_ll) = timing::best(&ev, from.timing, family.free());
    Some(Estimate {
        shape,
        correct,
        noise,
        timing,
        signs_ll,
        timing_ll,
    })
}

/// The values a scan tries of one of the shape's parts, each with its
/// threshold lowered where it must be for the events to have been seen.
fn candidates(person: &Person, shape: Shape, part: usize) -> Vec<Shape> {
    let tried: Vec<Shape> = match part {
        // The window shifted; its near end d, its far end d + j held; its
        // far end, d held: a window too wide (as one starts where feedback
        // collides) narrows from either side.
        0 => (0..=MAX_LATENESS - shape.jitter)
            .map(|delay| Shape { delay, ..shape })
            .collect(),
        4 => {
            let far = shape.delay + shape.jitter;
            (0..=far)
                .map(|delay| Shape {
                    delay,
                    jitter: far - delay,
                    ..shape
                })
                .collect()
        }
        1 => (0..=MAX_LATENESS - shape.delay)
            .map(|jitter| Shape { jitter, ..shape })
            .collect(),
        2 => (1..=MAX_HORIZON)
            .map(|horizon| Shape { horizon, ..shape })
            .collect(),
        _ => person
            .thresholds(shape)
            .into_iter()
            .map(|threshold| Shape { threshold, ..shape })
            .collect(),
    };
    tried.into_iter().map(|s| person.feasible(s)).collect()
}

/// The parts of the shape a family fits.
pub fn parts(family: Family) -> Vec<usize> {
    let mut v = Vec::new();
    if family.late {
        v.extend([0, 1]);
    }
    if family.judges {
        v.extend([2, 3]);
    }
    v
}

/// The maximum-likelihood trainer of `family`, from `from` (the last
/// model's), in at most `rounds` of scans.
pub fn search(person: &Person, family: Family, from: &Estimate, rounds: usize) -> Estimate {
    let mut best = continuous(person, from.shape, from, family).unwrap_or_else(|| from.clone());
    for _ in 0..rounds {
        let before = best.shape;
        let scans = parts(family).into_iter().flat_map(|p| match p {
            1 => vec![4, 1],
            p => vec![p],
        });
        for part in scans {
            let scanned = candidates(person, best.shape, part)
                .into_iter()
                .filter_map(|s| Some((quick(person, s, &best, family)?, s)))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, shape)) = scanned {
                if let Some(e) = continuous(person, shape, &best, family) {
                    if e.ll() > best.ll() {
                        best = e;
                    }
                }
            }
        }
        if best.shape == before {
            break;
        }
    }
    best
}

/// The log-likelihood at `shape`, c refitted, the timing as `at` has it.
/// With `noisy`, τ is refitted too: the horizon and the noise trade off.
fn held(person: &Person, shape: Shape, at: &Estimate, family: Family, noisy: bool) -> Option<f64> {
    let ev = person.evidence(shape)?;
    let s = match noisy {
        true => signs::best(&ev, true, None).2,
        false => {
            let xs = signs::beliefs(&ev, at.noise);
            signs::log_likelihood(&xs, signs::best_correct(&xs))
        }
    };
    Some(s + timing::log_likelihood(&ev, &at.timing, family.free()))
}

/// The profile of one part of the shape: each value's log-likelihood, c
/// refitted and the timing held; the delay and the jitter, which trade
/// off, each with the other refitted within `REACH` of its estimate.
pub fn profile(person: &Person, at: &Estimate, family: Family, part: usize) -> Vec<(f64, f64)> {
    const REACH: u32 = 8;
    let near = |v: u32, most: u32| v.saturating_sub(REACH)..=(v + REACH).min(most);
    let values: Vec<Shape> = match part {
        0 => (0..=MAX_LATENESS)
            .map(|delay| Shape {
                delay,
                jitter: 0,
                ..at.shape
            })
            .collect(),
        1 => (0..=MAX_LATENESS)
            .map(|jitter| Shape {
                jitter,
                delay: 0,
                ..at.shape
            })
            .collect(),
        _ => candidates(person, at.shape, part),
    };
    values
        .into_iter()
        .filter_map(|s| {
            let (v, others): (f64, Vec<Shape>) = match part {
                0 => (
                    f64::from(s.delay),
                    near(at.shape.jitter, MAX_LATENESS - s.delay)
                        .map(|jitter| Shape { jitter, ..s })
                        .collect(),
                ),
                1 => (
                    f64::from(s.jitter),
                    near(at.shape.delay, MAX_LATENESS - s.jitter)
                        .map(|delay| Shape { delay, ..s })
                        .collect(),
                ),
                2 => (f64::from(s.horizon), vec![s]),
                _ => (f64::from(s.threshold), vec![s]),
            };
            let best = others
                .into_iter()
                .filter_map(|o| {
                    held(
                        person,
                        person.feasible(o),
                        at,
                        family,
                        part == 2 && family.judges,
                    )
                })
                .reduce(f64::max)?;
            Some((v, best))
        })
        .collect()
}

/// The start of every search: §5's trainer at the log's own rates.
pub fn start(person: &Person) -> Estimate {
    let p = person.events() as f64 / person.steps().max(1) as f64;
    Estimate {
        shape: Shape::PROMPT,
        correct: 1.0,
        noise: 0.0,
        timing: [p.clamp(1e-6, 1.0), 0.01, 0.05, 0.0],
        signs_ll: f64::NEG_INFINITY,
        timing_ll: 0.0,
    }
}
