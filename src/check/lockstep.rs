//! The lockstep check: the same trials from step 0 on a backend and the
//! reference, their largest differences at checkpoints.

use super::{differences, header, models, row, Snapshot, LOCKSTEP_HORIZON, LOCKSTEP_TOL};
use crate::backend::dense::State;
use crate::backend::gpu::{Batch, Gpu};
use crate::backend::lazy::Lazy;
use crate::backend::trial::step_all;
use crate::backend::Backend;
use crate::model::Model;
use crate::sweep::{Sweep, Trial};
use std::fmt::Write;

/// A backend's copies of the trials, stepped from step 0 beside the reference.
pub trait Copies {
    fn advance(&mut self, to: u32) -> anyhow::Result<()>;
    fn snapshots(&self) -> anyhow::Result<Vec<Snapshot>>;
}

/// The trials resident on the GPU, in the lazy kernel that runs sweeps.
struct GpuCopies<'a> {
    gpu: &'a Gpu,
    models: &'a [Model],
    batch: Batch,
}

impl Copies for GpuCopies<'_> {
    fn advance(&mut self, to: u32) -> anyhow::Result<()> {
        self.gpu.advance(&mut self.batch, to, &|_| ())
    }

    fn snapshots(&self) -> anyhow::Result<Vec<Snapshot>> {
        let back = self.gpu.read_back(&self.batch)?;
        let weights = self.gpu.read_lazy_weights(&self.batch, self.models)?;
        let active = self.gpu.read_active(&self.batch)?;
        let n = self.models[0].layout.features;
        let own = self
            .gpu
            .read_own(&self.batch, |k| self.models[k].agent.rule.own_len(n))?;
        let trials = back.states.len();
        let (n3, m) = (weights.len() / trials, active.len() / trials);
        Ok(back
            .states
            .iter()
            .enumerate()
            .map(|(i, s)| Snapshot {
                theta: s.theta,
                human: s.human,
                vectors: weights[i * n3..(i + 1) * n3].to_vec(),
                rule: self.models[i].agent.rule.own_weights(&own[i]),
                active: active[i * m..(i + 1) * m].to_vec(),
            })
            .collect())
    }
}

/// The trials on the fast CPU backend.
struct LazyCopies<'a> {
    models: &'a [Model],
    fused: bool,
    states: Vec<Lazy>,
    alive: Vec<bool>,
    t: u32,
}

impl Copies for LazyCopies<'_> {
    fn advance(&mut self, to: u32) -> anyhow::Result<()> {
        if self.fused {
            self.advance_fused(to)?;
        } else {
            step_all(self.models, &mut self.states, &mut self.alive, self.t, to)?;
        }
        self.t = to;
        Ok(())
    }

    fn snapshots(&self) -> anyhow::Result<Vec<Snapshot>> {
        Ok(self
            .states
            .iter()
            .zip(self.models)
            .map(|(s, m)| Snapshot {
                theta: s.theta,
                human: s.human,
                vectors: s.weights(m).concat(),
                rule: m.agent.rule.own_weights(&s.own),
                active: s.active().to_vec(),
            })
            .collect())
    }
}

impl LazyCopies<'_> {
    #[cfg(feature = "fused")]
    fn advance_fused(&mut self, to: u32) -> anyhow::Result<()> {
        let mut fused: Vec<_> = self
            .states
            .iter_mut()
            .map(crate::backend::cpu::Fused)
            .collect();
        step_all(self.models, &mut fused, &mut self.alive, self.t, to)
    }

    #[cfg(not(feature = "fused"))]
    fn advance_fused(&mut self, _to: u32) -> anyhow::Result<()> {
        anyhow::bail!(super::NO_FUSED)
    }
}

/// Which backend the check compares with the reference.
pub enum Subject<'a> {
    Gpu(&'a Gpu),
    /// The fast CPU backend; `fused`: with the multiply-adds the shaders
    /// write fused, as a GPU driver may (`model::fused`, a build with the
    /// `fused` feature).
    Cpu {
        cutoff: f64,
        fused: bool,
    },
}

impl Subject<'_> {
    pub(super) fn name(&self) -> String {
        match self {
            Subject::Gpu(g) => g.label(),
            Subject::Cpu { fused: false, .. } => "cpu".into(),
            Subject::Cpu { fused: true, .. } => "cpu, its multiply-adds fused".into(),
        }
    }

    fn copies<'m>(
        &'m self,
        sweep: &Sweep,
        models: &'m [Model],
    ) -> anyhow::Result<Box<dyn Copies + 'm>> {
        Ok(match self {
            Subject::Gpu(gpu) => Box::new(GpuCopies {
                gpu,
                models,
                batch: gpu.upload_lazy(
                    models,
                    sweep.steps,
                    sweep.bin_steps,
                    gpu.follow(sweep, &models[0].layout),
                )?,
            }),
            Subject::Cpu { cutoff, fused } => Box::new(LazyCopies {
                models,
                fused: *fused,
                states: models
                    .iter()
                    .map(|m| Lazy::new(m, *cutoff, sweep.steps))
                    .collect(),
                alive: vec![true; models.len()],
                t: 0,
            }),
        })
    }
}

/// The same trials from step 0 on the reference and on another backend.
struct Pair<'m> {
    models: &'m [Model],
    copies: Box<dyn Copies + 'm>,
    states: Vec<State>,
    alive: Vec<bool>,
    t: u32,
}

impl<'m> Pair<'m> {
    fn new(subject: &'m Subject, sweep: &Sweep, models: &'m [Model]) -> anyhow::Result<Pair<'m>> {
        Ok(Pair {
            models,
            copies: subject.copies(sweep, models)?,
            states: models.iter().map(State::new).collect(),
            alive: vec![true; models.len()],
            t: 0,
        })
    }

    fn advance(&mut self, to: u32) -> anyhow::Result<()> {
        self.copies.advance(to)?;
        step_all(self.models, &mut self.states, &mut self.alive, self.t, to)?;
        self.t = to;
        Ok(())
    }

    /// The largest differences over the trials still running, and how many
    /// of them have other active tiles than the reference.
    fn compare(&self) -> anyhow::Result<([f32; 5], usize)> {
        let copies = self.copies.snapshots()?;
        let mut worst = [0.0f32; 5];
        let mut other_tiles = 0;
        for (i, ((s, model), c)) in self.states.iter().zip(self.models).zip(&copies).enumerate() {
            if !self.alive[i] {
                continue;
            }
            let d = differences(model, s, c);
            for (w, x) in worst.iter_mut().zip(d) {
                *w = w.max(x);
            }
            other_tiles += usize::from(c.active != s.active);
        }
        Ok((worst, other_tiles))
    }
}

/// The lockstep check over the first `steps` steps, at checkpoints 1, 2, 5,
/// 10, 20, 50, …; where a checkpoint first exceeds the tolerance, the run is
/// repeated and compared step by step since the previous checkpoint, to name
/// the first step over it.
pub fn lockstep(
    subject: &Subject,
    sweep: &Sweep,
    trials: &[Trial],
    steps: u32,
) -> anyhow::Result<(String, bool)> {
    let models = models(sweep, trials);
    let mut pair = Pair::new(subject, sweep, &models)?;
    let steps = steps.min(sweep.steps);
    let mut text = format!(
        "lockstep ({} trials from step 0; largest scaled |Δ| at each checkpoint, and trials\n  whose active tiles differ):\n",
        trials.len()
    );
    let _ = writeln!(
        text,
        "{}  {:>7}",
        header(&["θ", "μ", "σ", "H", "weights"]),
        "tiles≠"
    );
    let over = |w: &[f32; 5]| w.iter().any(|&w| w > LOCKSTEP_TOL);
    let mut first_over = None;
    let mut last_within = 0;
    for checkpoint in checkpoints(steps) {
        pair.advance(checkpoint)?;
        let (worst, other_tiles) = pair.compare()?;
        if over(&worst) && first_over.is_none() {
            first_over = Some(checkpoint);
        }
        if first_over.is_none() {
            last_within = checkpoint;
        }
        let mark = if over(&worst) { "  over" } else { "" };
        let _ = writeln!(text, "{}  {other_tiles:>7}{mark}", row(checkpoint, &worst));
    }
    let first = match first_over {
        None => None,
        Some(c) => {
            let mut replay = Pair::new(subject, sweep, &models)?;
            replay.advance(last_within)?;
            let mut first = c;
            for t in last_within + 1..=c {
                replay.advance(t)?;
                if over(&replay.compare()?.0) {
                    first = t;
                    break;
                }
            }
            Some(first)
        }
    };
    let passed = first.is_none_or(|f| f > LOCKSTEP_HORIZON);
    let verdict = if passed { "pass" } else { "FAIL" };
    let first = match first {
        None => format!("no trial over it in {steps} steps"),
        Some(f) => format!("first exceeded at step {f}"),
    };
    let _ = writeln!(text, "  tolerance {LOCKSTEP_TOL:.0e} over the first {LOCKSTEP_HORIZON} steps: {verdict} ({first})");
    Ok((text, passed))
}

pub(super) fn checkpoints(steps: u32) -> Vec<u32> {
    let mut c: Vec<u32> = (0..10)
        .flat_map(|e| [1, 2, 5].map(|m| m * 10u32.pow(e)))
        .take_while(|&x| x < steps)
        .collect();
    c.push(steps);
    c
}
