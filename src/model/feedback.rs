//! MODEL.md §5: the simulated human trainer, with TRAINERS.md §A's
//! imperfections: a change too small to see, and feedback that arrives late.

use super::params::{Params, MAX_LATENESS};
use super::rng::{draw, uniform, Purpose};

/// Slots of the ring in which feedback waits to arrive: one per step of the
/// longest lateness, and the step it is received on.
pub const PENDING: usize = MAX_LATENESS as usize + 1;

#[derive(Clone, Debug)]
pub struct Trainer {
    pub p_feedback: f32,
    pub p_correct: f32,
    pub smear: f32,
    pub scale: f32,
    /// ε, rad.
    pub threshold: f32,
    /// d and j, steps.
    pub delay: u32,
    pub jitter: u32,
}

impl Trainer {
    pub fn new(p: &Params) -> Trainer {
        Trainer {
            p_feedback: p.p_feedback,
            p_correct: p.p_correct,
            smear: p.smear,
            scale: p.feedback_scale,
            threshold: p.perception_threshold,
            delay: p.feedback_delay,
            jitter: p.delay_jitter,
        }
    }

    /// The feedback given about the action of step `t`, in {−1, 0, +1}.
    /// The correct feedback is +1 when the step brought the arm closer to
    /// θ*(t+1), −1 otherwise (a tie is −1). A draw u ∈ (0, 1] succeeds when
    /// u ≤ p, so p = 0 never and p = 1 always succeeds. A change of the
    /// error smaller than ε goes unseen: no feedback, whatever the draws.
    #[inline(always)]
    pub fn feedback(
        &self,
        key: [u32; 2],
        t: u32,
        theta: f32,
        theta_next: f32,
        target_next: f32,
    ) -> f32 {
        if uniform(draw(key, t, Purpose::FeedbackGiven, 0)[0]) > self.p_feedback {
            return 0.0;
        }
        let (after, before) = (
            (theta_next - target_next).abs(),
            (theta - target_next).abs(),
        );
        if (after - before).abs() < self.threshold {
            return 0.0;
        }
        let correct = if after < before { 1.0 } else { -1.0 };
        if uniform(draw(key, t, Purpose::FeedbackCorrect, 0)[0]) <= self.p_correct {
            correct
        } else {
            -correct
        }
    }

    /// How many steps after step t + 1 the feedback about step t arrives:
    /// d + k, k = ⌊(j + 1)·w / 2²⁴⌋ from the top 24 bits w of a draw, in
    /// integers so that every backend gets the same k.
    #[inline(always)]
    pub fn lateness(&self, key: [u32; 2], t: u32) -> u32 {
        if self.jitter == 0 {
            return self.delay;
        }
        let w = draw(key, t, Purpose::FeedbackDelay, 0)[0] >> 8;
        self.delay + ((w * (self.jitter + 1)) >> 24)
    }

    /// h_{t+1}: the feedback received after step t, from what was `given`
    /// about step t and what `pending` holds of earlier steps. Slot s of the
    /// ring sums the feedback that arrives after step s (mod its length);
    /// feedback on time skips it.
    #[inline(always)]
    pub fn receive(&self, pending: &mut [f32; PENDING], key: [u32; 2], t: u32, given: f32) -> f32 {
        if self.delay == 0 && self.jitter == 0 {
            return given;
        }
        if given != 0.0 {
            let at = t as usize + self.lateness(key, t) as usize;
            pending[at % PENDING] += given;
        }
        std::mem::take(&mut pending[t as usize % PENDING])
    }

    /// H_{t+1} = smear·H_t + β·h_{t+1}.
    pub fn smear(&self, human: f32, h: f32) -> f32 {
        self.smear * human + self.scale * h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trainer(p_feedback: f32, p_correct: f32) -> Trainer {
        Trainer {
            p_feedback,
            p_correct,
            smear: 0.5,
            scale: 1.0,
            threshold: 0.0,
            delay: 0,
            jitter: 0,
        }
    }

    #[test]
    fn a_change_below_the_threshold_goes_unseen() {
        let tr = Trainer {
            threshold: 0.05,
            ..trainer(1.0, 1.0)
        };
        for t in 0..100 {
            // The error falls by 0.04: unseen; by 0.1: seen.
            assert_eq!(tr.feedback([1, 2], t, 0.64, 0.6, 0.5), 0.0);
            assert_eq!(tr.feedback([1, 2], t, 0.7, 0.6, 0.5), 1.0);
        }
    }

    #[test]
    fn feedback_arrives_exactly_d_plus_k_steps_late_and_adds_up() {
        let key = [3, 4];
        for (delay, jitter) in [(0, 0), (5, 0), (0, 3), (7, 4), (0, 63), (63, 0), (20, 43)] {
            let tr = Trainer {
                delay,
                jitter,
                ..trainer(1.0, 1.0)
            };
            let steps = 400u32;
            let mut pending = [0.0; PENDING];
            let mut expected = vec![0.0f32; steps as usize + 64];
            let mut received = Vec::new();
            for t in 0..steps {
                // Feedback given on every third step, +1 or −1 by turns.
                let given = [1.0, 0.0, 0.0, -1.0, 0.0, 0.0][t as usize % 6];
                let k = tr.lateness(key, t);
                assert!(k >= delay && k <= delay + jitter, "{k}");
                // About step t, received after step t + k.
                expected[(t + k) as usize] += given;
                received.push(tr.receive(&mut pending, key, t, given));
            }
            assert_eq!(
                received,
                expected[..steps as usize],
                "d = {delay}, j = {jitter}"
            );
            // What is due after the last step never arrives, and stays in the ring.
            let late: f32 = expected[steps as usize..].iter().map(|x| x.abs()).sum();
            assert_eq!(late, pending.iter().map(|x| x.abs()).sum::<f32>());
        }
        // Arrivals on one step add up: two feedbacks one step apart, the
        // first a step later than the second.
        let tr = Trainer {
            delay: 0,
            jitter: 1,
            ..trainer(1.0, 1.0)
        };
        let (t, u) = (0..1000)
            .map(|t| (t, t + 1))
            .find(|&(t, u)| tr.lateness(key, t) == 1 && tr.lateness(key, u) == 0)
            .unwrap();
        let mut pending = [0.0; PENDING];
        assert_eq!(tr.receive(&mut pending, key, t, 1.0), 0.0);
        assert_eq!(tr.receive(&mut pending, key, u, 1.0), 2.0);
    }

    #[test]
    fn the_jitter_is_uniform() {
        let tr = Trainer {
            delay: 2,
            jitter: 3,
            ..trainer(1.0, 1.0)
        };
        let mut counts = [0u32; 4];
        for t in 0..40_000 {
            counts[(tr.lateness([5, 6], t) - 2) as usize] += 1;
        }
        for c in counts {
            assert!((9_500..10_500).contains(&c), "{counts:?}");
        }
    }

    #[test]
    fn never_and_always() {
        let key = [1, 2];
        for t in 0..1000 {
            assert_eq!(trainer(0.0, 1.0).feedback(key, t, 1.0, 0.9, 0.5), 0.0);
            // Closer to the target: correct is +1.
            assert_eq!(trainer(1.0, 1.0).feedback(key, t, 1.0, 0.9, 0.5), 1.0);
            assert_eq!(trainer(1.0, 0.0).feedback(key, t, 1.0, 0.9, 0.5), -1.0);
            // A tie is −1.
            assert_eq!(trainer(1.0, 1.0).feedback(key, t, 1.0, 1.0, 0.5), -1.0);
        }
    }

    #[test]
    fn rates_match_the_probabilities() {
        let tr = trainer(0.3, 0.8);
        let (mut given, mut right) = (0, 0);
        for t in 0..20_000 {
            let h = tr.feedback([9, 9], t, 1.0, 0.9, 0.5);
            if h != 0.0 {
                given += 1;
                if h == 1.0 {
                    right += 1;
                }
            }
        }
        let rate = given as f64 / 20_000.0;
        let correct = right as f64 / given as f64;
        assert!((rate - 0.3).abs() < 0.015, "rate {rate}");
        assert!((correct - 0.8).abs() < 0.02, "correct {correct}");
    }

    #[test]
    fn smearing_decays_geometrically() {
        let tr = trainer(1.0, 1.0);
        assert_eq!(tr.smear(0.0, 1.0), 1.0);
        assert_eq!(tr.smear(1.0, 0.0), 0.5);
        assert_eq!(tr.smear(0.5, -1.0), -0.75);
    }
}
