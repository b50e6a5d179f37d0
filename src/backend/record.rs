//! MODEL.md §6: what a trial reports, accumulated step by step.

/// One bin of a learning curve: means over the bin's steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Bin {
    /// One past the last step of the bin that ran.
    pub step_end: u32,
    pub tracking_error: f32,
    pub mdp_reward: f32,
    pub human_reward: f32,
    pub feedback_count: u32,
    pub sigma: f32,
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
}

/// Accumulates a trial's curve and final error as its steps run.
pub struct Recorder {
    steps: u32,
    bin_steps: u32,
    final_from: u32,
    final_sum: f64,
    sums: [f64; 4],
    feedbacks: u32,
    in_bin: u32,
    steps_run: u32,
    bins: Vec<Bin>,
}

impl Recorder {
    pub fn new(steps: u32, bin_steps: u32) -> Recorder {
        Recorder {
            steps,
            bin_steps,
            final_from: final_from(steps),
            final_sum: 0.0,
            sums: [0.0; 4],
            feedbacks: 0,
            in_bin: 0,
            steps_run: 0,
            bins: Vec::with_capacity(steps.div_ceil(bin_steps) as usize),
        }
    }

    /// Records step `t`: e_{t+1}, r_{t+1}, H_{t+1}, whether feedback was given, and σ.
    pub fn step(
        &mut self,
        t: u32,
        error: f32,
        mdp_reward: f32,
        human_reward: f32,
        feedback: bool,
        sigma: f32,
    ) {
        if t >= self.final_from {
            self.final_sum += f64::from(error);
        }
        for (s, x) in self
            .sums
            .iter_mut()
            .zip([error, mdp_reward, human_reward, sigma])
        {
            *s += f64::from(x);
        }
        self.feedbacks += u32::from(feedback);
        self.in_bin += 1;
        self.steps_run = t + 1;
        if self.in_bin == self.bin_steps {
            self.close_bin();
        }
    }

    fn close_bin(&mut self) {
        let n = f64::from(self.in_bin);
        self.bins.push(Bin {
            step_end: self.steps_run,
            tracking_error: (self.sums[0] / n) as f32,
            mdp_reward: (self.sums[1] / n) as f32,
            human_reward: (self.sums[2] / n) as f32,
            feedback_count: self.feedbacks,
            sigma: (self.sums[3] / n) as f32,
        });
        self.sums = [0.0; 4];
        self.feedbacks = 0;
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
        let mut r = Recorder::new(10, 4);
        for t in 0..10 {
            r.step(t, t as f32, 1.0, 0.0, t % 2 == 0, 2.0);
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
        let mut r = Recorder::new(100, 10);
        for t in 0..25 {
            r.step(t, 1.0, 1.0, 0.0, false, 1.0);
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
