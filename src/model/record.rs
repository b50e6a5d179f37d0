//! MODEL.md §6: what a trial reports, accumulated step by step.
//!
//! The `outcomes!` table below is the one list of what a step reports: one
//! entry per curve column, with how it accumulates over a bin. It generates
//! [`StepReport`], [`Bin`], the recorder's sums, [`COLUMNS`] (which the curves
//! schema, docs/OUTPUT.md's table and the GPU's bin layout read), and the WGSL
//! constants that place each column in the GPU's `bins` buffer. Adding a
//! column is one entry here plus one accumulation per language: in
//! [`StepReport::of`] and in `shaders/transition.wgsl`'s `record_step`.

use crate::model::Transition;

/// How a column accumulates over a bin's steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Accumulate {
    /// The mean of the steps' values, as f32.
    Mean,
    /// The number of steps whose value is 1, as u32.
    Count,
    /// The sum of the steps' whole values, as i32.
    Sum,
}

/// One curve column: its name (in Parquet too), accumulation and meaning.
#[derive(Debug)]
pub struct Column {
    pub name: &'static str,
    pub accumulate: Accumulate,
    pub doc: &'static str,
}

macro_rules! outcomes {
    ($( $(#[doc = $doc:literal])+ $name:ident : $acc:ident; )+) => {
        /// What one step reports: one value per curve column, as f32 (a
        /// `Count` column's value is 0 or 1).
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct StepReport {
            $( $(#[doc = $doc])+ pub $name: f32, )+
            /// θ_{t+1} and the sign of the feedback given about step t (0
            /// for none): not curve columns, but what a trial that records
            /// its feedback keeps of every step (output/feedback.rs).
            pub theta: f32,
            pub sign: f32,
        }

        /// One bin of a learning curve.
        #[derive(Clone, Debug, PartialEq)]
        pub struct Bin {
            /// One past the last step of the bin that ran.
            pub step_end: u32,
            $( $(#[doc = $doc])+ pub $name: outcomes!(@ty $acc), )+
        }

        /// The curve columns after `trial_id`, `bin` and `step_end`, in order.
        pub const COLUMNS: &[Column] = &[
            $( Column {
                name: stringify!($name),
                accumulate: Accumulate::$acc,
                doc: concat!($($doc),+),
            }, )+
        ];

        impl StepReport {
            /// The values in column order.
            pub fn values(&self) -> [f32; COLUMNS.len()] {
                [$( self.$name ),+]
            }
        }

        impl Bin {
            /// A bin of `n` steps from its sums, in column order.
            pub fn from_sums(step_end: u32, sums: &[f64], n: f64) -> Bin {
                let mut next = sums.iter().copied();
                Bin {
                    step_end,
                    $( $name: outcomes!(@finish $acc, next.next().expect("one sum per column"), n), )+
                }
            }

            /// Column `c`'s value (exact in f64 for both kinds).
            pub fn value(&self, c: usize) -> f64 {
                [$( f64::from(self.$name) ),+][c]
            }
        }
    };
    (@ty Mean) => { f32 };
    (@ty Count) => { u32 };
    (@ty Sum) => { i32 };
    (@finish Mean, $sum:expr, $n:expr) => { ($sum / $n) as f32 };
    (@finish Count, $sum:expr, $n:expr) => { $sum as u32 };
    (@finish Sum, $sum:expr, $n:expr) => { $sum as i32 };
}

outcomes! {
    /// Mean |θ − θ*| over the bin, rad.
    tracking_error: Mean;
    /// Mean MDP reward.
    mdp_reward: Mean;
    /// Mean of what the feedback added to the agent's reward, as its rule adds it (TRAINERS.md §B: the smeared H, the learned Ĥ, or 0).
    human_reward: Mean;
    /// Feedbacks given in the bin.
    feedback_count: Count;
    /// The signed sum of the feedback received in the bin (it differs from what was given once feedback is late).
    feedback_received: Sum;
    /// Mean policy standard deviation σ.
    sigma: Mean;
    /// The fraction of the bin's steps at which the trainer was attentive (TRAINERS.md §E; 1 when `attention_on` = 0).
    attentive: Mean;
}

impl StepReport {
    /// What step t reports: e_{t+1}, r_{t+1}, what the feedback added to the
    /// reward (H_{t+1}, Ĥ(s_t, a_t) or 0), whether feedback was
    /// given, h_{t+1}, σ_t and whether the trainer was attentive. Mirrored by `record_step` in
    /// shaders/transition.wgsl.
    pub fn of(tr: &Transition, sigma: f32) -> StepReport {
        StepReport {
            tracking_error: tr.error,
            mdp_reward: tr.mdp_reward,
            human_reward: tr.shaping,
            feedback_count: if tr.given != 0.0 { 1.0 } else { 0.0 },
            feedback_received: tr.feedback,
            sigma,
            attentive: if tr.attended { 1.0 } else { 0.0 },
            theta: tr.theta,
            sign: tr.given,
        }
    }
}

/// Per trial and bin, the GPU's `bins` buffer holds one f32 sum per column,
/// then the bin's step count.
pub const BIN_FIELDS: usize = COLUMNS.len() + 1;

/// The WGSL constants that place each column in a bin of the GPU's `bins`
/// buffer (`BIN_TRACKING_ERROR`, …, `BIN_STEPS`, `BIN_FIELDS`), prepended to
/// every shader module so that no shader hard-codes them.
pub fn wgsl_constants() -> String {
    let mut s = String::from("// Generated from model/record.rs's outcomes! table.\n");
    for (i, c) in COLUMNS.iter().enumerate() {
        s += &format!("const BIN_{}: u32 = {i}u;\n", c.name.to_ascii_uppercase());
    }
    s += &format!("const BIN_STEPS: u32 = {}u;\n", COLUMNS.len());
    s += &format!("const BIN_FIELDS: u32 = {BIN_FIELDS}u;\n");
    s
}

/// Everything a trial reports.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialOutcome {
    /// Mean tracking error over the last half of the steps; `None` if the trial diverged.
    pub final_error: Option<f64>,
    pub diverged: bool,
    /// Steps that ran: all of them unless the trial diverged.
    pub steps_run: u32,
    pub bins: Vec<Bin>,
    /// Where the trial records its feedback (`record_feedback`): each step's
    /// θ_{t+1} and the sign given about it, step by step as they ran.
    pub path: Option<Vec<[f32; 2]>>,
}

/// Accumulates a trial's curve and final error as its steps run.
#[derive(Clone, Debug)]
pub struct Recorder {
    steps: u32,
    bin_steps: u32,
    final_from: u32,
    final_sum: f64,
    sums: [f64; COLUMNS.len()],
    in_bin: u32,
    steps_run: u32,
    bins: Vec<Bin>,
    path: Option<Vec<[f32; 2]>>,
}

impl Recorder {
    /// A recorder of a trial of `steps` in bins of `bin_steps`, which keeps
    /// its path where it `records` its feedback.
    pub fn new(steps: u32, bin_steps: u32, records: bool) -> Recorder {
        Recorder {
            steps,
            bin_steps,
            final_from: final_from(steps),
            final_sum: 0.0,
            sums: [0.0; COLUMNS.len()],
            in_bin: 0,
            steps_run: 0,
            bins: Vec::with_capacity(steps.div_ceil(bin_steps) as usize),
            path: records.then(|| Vec::with_capacity(steps as usize)),
        }
    }

    /// Whether every step of the trial was recorded.
    pub fn done(&self) -> bool {
        self.steps_run == self.steps
    }

    /// Records what step `t` reported.
    pub fn step(&mut self, t: u32, report: &StepReport) {
        if t >= self.final_from {
            self.final_sum += f64::from(report.tracking_error);
        }
        for (s, x) in self.sums.iter_mut().zip(report.values()) {
            *s += f64::from(x);
        }
        if let Some(path) = &mut self.path {
            path.push([report.theta, report.sign]);
        }
        self.in_bin += 1;
        self.steps_run = t + 1;
        if self.in_bin == self.bin_steps {
            self.close_bin();
        }
    }

    fn close_bin(&mut self) {
        let n = f64::from(self.in_bin);
        self.bins
            .push(Bin::from_sums(self.steps_run, &self.sums, n));
        self.sums = [0.0; COLUMNS.len()];
        self.in_bin = 0;
    }

    /// Ends the trial; a diverged trial keeps its curve up to its last step.
    pub fn finish(mut self, diverged: bool) -> TrialOutcome {
        if self.in_bin > 0 {
            self.close_bin();
        }
        let final_steps = self.steps - self.final_from;
        TrialOutcome {
            final_error: (!diverged).then(|| self.final_sum / f64::from(final_steps)),
            diverged,
            steps_run: self.steps_run,
            bins: self.bins,
            path: self.path,
        }
    }

    /// The outcome of a trial stopped before its end (or its curve so far):
    /// its bins up to its last step, the last one partial, no final error.
    pub fn stopped(mut self) -> TrialOutcome {
        if self.in_bin > 0 {
            self.close_bin();
        }
        TrialOutcome {
            final_error: None,
            diverged: false,
            steps_run: self.steps_run,
            bins: self.bins,
            path: self.path,
        }
    }
}

/// The first step of the "last half": the last ⌊steps/2⌋ steps, at least one.
pub fn final_from(steps: u32) -> u32 {
    steps - (steps / 2).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_and_final_error() {
        let mut r = Recorder::new(10, 4, false);
        for t in 0..10 {
            let report = StepReport {
                tracking_error: t as f32,
                mdp_reward: 1.0,
                feedback_count: if t % 2 == 0 { 1.0 } else { 0.0 },
                sigma: 2.0,
                ..StepReport::default()
            };
            r.step(t, &report);
        }
        let out = r.finish(false);
        assert_eq!(out.final_error, Some((5.0 + 6.0 + 7.0 + 8.0 + 9.0) / 5.0));
        assert_eq!(out.bins.len(), 3);
        assert_eq!(out.bins[0].step_end, 4);
        assert_eq!(out.bins[0].tracking_error, 1.5);
        assert_eq!(out.bins[0].feedback_count, 2);
        assert_eq!(out.bins[2].step_end, 10);
        assert_eq!(out.bins[2].tracking_error, 8.5);
    }

    #[test]
    fn a_diverged_trial_keeps_its_curve() {
        let mut r = Recorder::new(100, 10, false);
        for t in 0..25 {
            let report = StepReport {
                tracking_error: 1.0,
                mdp_reward: 1.0,
                sigma: 1.0,
                ..StepReport::default()
            };
            r.step(t, &report);
        }
        let out = r.finish(true);
        assert_eq!(out.final_error, None);
        assert_eq!(out.steps_run, 25);
        assert_eq!(
            out.bins.iter().map(|b| b.step_end).collect::<Vec<_>>(),
            vec![10, 20, 25]
        );
    }

    #[test]
    fn last_half() {
        assert_eq!(final_from(10_000), 5_000);
        assert_eq!(final_from(7), 4);
        assert_eq!(final_from(1), 0);
    }
}
