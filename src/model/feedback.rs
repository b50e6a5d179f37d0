//! MODEL.md §5: the simulated human trainer.

use super::params::Params;
use super::rng::{draw, uniform, Purpose};

#[derive(Clone, Debug)]
pub struct Trainer {
    pub p_feedback: f32,
    pub p_correct: f32,
    pub smear: f32,
    pub scale: f32,
}

impl Trainer {
    pub fn new(p: &Params) -> Trainer {
        Trainer {
            p_feedback: p.p_feedback,
            p_correct: p.p_correct,
            smear: p.smear,
            scale: p.feedback_scale,
        }
    }

    /// h_{t+1} ∈ {−1, 0, +1}: the feedback after the action of step `t`.
    /// The correct feedback is +1 when the step brought the arm closer to
    /// θ*(t+1), −1 otherwise (a tie is −1). A draw u ∈ (0, 1] succeeds when
    /// u ≤ p, so p = 0 never and p = 1 always succeeds.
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
        let correct = if (theta_next - target_next).abs() < (theta - target_next).abs() {
            1.0
        } else {
            -1.0
        };
        if uniform(draw(key, t, Purpose::FeedbackCorrect, 0)[0]) <= self.p_correct {
            correct
        } else {
            -correct
        }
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
