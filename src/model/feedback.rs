//! MODEL.md §5: the simulated human trainer, with TRAINERS.md §A's
//! imperfections (a change too small to see, feedback that arrives late) and
//! §E's (hindsight, noise, inattention, fatigue).

use super::fused::mad;
use super::params::{Params, MAX_HORIZON, MAX_LATENESS};
use super::rng::{draw, ln, uniform, Purpose};

/// Slots of the ring in which feedback waits to arrive: one per step of the
/// longest lateness, and the step it is received on.
pub const PENDING: usize = MAX_LATENESS as usize + 1;

/// Slots of the ring of past angles: θ_j at slot j mod HISTORY, for every
/// j the longest horizon reaches back to.
pub const HISTORY: usize = MAX_HORIZON as usize + 1;

crate::twin::twin_struct! {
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
        /// k, steps (§E).
        pub horizon: u32,
        /// τ, rad (§E).
        pub noise: f32,
        /// 1/`attention_on` and 1/`attention_off`: the chance, after a step, that
        /// an attentive trainer tires and that an inattentive one returns; 0 and
        /// 0 when always attentive.
        pub leave: f32,
        pub back: f32,
        /// ln P(feedback) and ln 2 / T, for the fatigue's test in logarithms;
        /// 0 and 0 when the trainer never tires.
        pub ln_p: f32,
        pub fade: f32,
    }
}

/// What the trainer carries from one step to the next.
#[derive(Clone, Debug, PartialEq)]
pub struct Memory {
    /// The feedback on its way (§A).
    pub pending: [f32; PENDING],
    /// θ_j at slot j mod HISTORY (§E's horizon): every slot θ_0 at the
    /// start, so that θ_j = θ_0 for j < 0.
    pub past: [f32; HISTORY],
    /// Whether the trainer is attentive at the current step (§E).
    pub attentive: bool,
}

impl Memory {
    /// Before step 0: nothing on its way, θ_0 throughout, attentive.
    pub fn new(theta: f32) -> Memory {
        Memory {
            pending: [0.0; PENDING],
            past: [theta; HISTORY],
            attentive: true,
        }
    }

    /// θ_{t+1−k}, where θ = θ_t.
    #[inline(always)]
    pub fn before(&self, horizon: u32, t: u32, theta: f32) -> f32 {
        if horizon == 1 {
            return theta;
        }
        self.past[((t + 1 + HISTORY as u32 - horizon) % HISTORY as u32) as usize]
    }

    /// After a finite step t: θ_{t+1} kept, the feedback on its way and the
    /// attention as the step left them.
    #[inline(always)]
    pub fn moved_on(&mut self, t: u32, theta: f32, pending: &[f32; PENDING], attentive: bool) {
        self.past[(t + 1) as usize % HISTORY] = theta;
        self.pending = *pending;
        self.attentive = attentive;
    }
}

impl Trainer {
    pub fn new(p: &Params) -> Trainer {
        let attends = p.attention_on > 0.0;
        let tires = p.feedback_half_life > 0.0;
        Trainer {
            p_feedback: p.p_feedback,
            p_correct: p.p_correct,
            smear: p.smear,
            scale: p.feedback_scale,
            threshold: p.perception_threshold,
            delay: p.feedback_delay,
            jitter: p.delay_jitter,
            horizon: p.trainer_horizon,
            noise: p.trainer_noise,
            leave: if attends {
                (1.0 / f64::from(p.attention_on)) as f32
            } else {
                0.0
            },
            back: if attends {
                (1.0 / f64::from(p.attention_off)) as f32
            } else {
                0.0
            },
            ln_p: if tires && p.p_feedback > 0.0 {
                ln(p.p_feedback)
            } else {
                0.0
            },
            fade: if tires {
                (std::f64::consts::LN_2 / f64::from(p.feedback_half_life)) as f32
            } else {
                0.0
            },
        }
    }

    /// The feedback given about the action of step `t`, in {−1, 0, +1}:
    /// none unless the trainer is `attentive` and chooses to speak
    /// (`speaks`); none if |Δ_t| < ε, Δ_t judged from θ_{t+1−k} = `before`;
    /// else the feedback it believes correct (`believed`), flipped unless a
    /// draw u ∈ (0, 1] is at most P(correct).
    #[inline(always)]
    pub fn feedback(
        &self,
        key: [u32; 2],
        t: u32,
        attentive: bool,
        before: f32,
        theta_next: f32,
        target_next: f32,
    ) -> f32 {
        if !(attentive && self.speaks(key, t)) {
            return 0.0;
        }
        let (after, before) = (
            (theta_next - target_next).abs(),
            (before - target_next).abs(),
        );
        if (after - before).abs() < self.threshold {
            return 0.0;
        }
        let correct = self.believed(key, t, after, before);
        if uniform(draw(key, t, Purpose::FeedbackCorrect, 0)[0]) <= self.p_correct {
            correct
        } else {
            -correct
        }
    }

    /// Whether the trainer gives feedback about step t: a draw u ∈ (0, 1] at
    /// most P(feedback)·2^(−t/T), tested as ln u ≤ ln P − t·ln 2/T (no
    /// exp, and the same polynomial ln on every backend). u ≤ P first, so
    /// P = 0 never and, untired, P = 1 always gives.
    #[inline(always)]
    fn speaks(&self, key: [u32; 2], t: u32) -> bool {
        let u = uniform(draw(key, t, Purpose::FeedbackGiven, 0)[0]);
        u <= self.p_feedback
            && (self.fade == 0.0 || ln(u) <= mad(-(t as f32), self.fade, self.ln_p))
    }

    /// The feedback the trainer believes correct, from the errors `after`
    /// and `before` (Δ = before − after): with τ = 0, +1 iff the arm came
    /// closer (a tie is −1); else +1 with probability σ(Δ/τ), tested as
    /// Δ ≥ τ·(ln u − ln(1 − u)) for a draw u ∈ (0, 1] (u = 1 is −1).
    #[inline(always)]
    fn believed(&self, key: [u32; 2], t: u32, after: f32, before: f32) -> f32 {
        let closer = if self.noise == 0.0 {
            after < before
        } else {
            let u = uniform(draw(key, t, Purpose::FeedbackNoise, 0)[0]);
            u < 1.0 && before - after >= self.noise * (ln(u) - ln(1.0 - u))
        };
        if closer {
            1.0
        } else {
            -1.0
        }
    }

    /// Whether the trainer is attentive at step t + 1, from step t's: an
    /// attentive one tires when a draw v ∈ (0, 1] is at most 1/on, an
    /// inattentive one returns when v ≤ 1/off.
    #[inline(always)]
    pub fn attend(&self, key: [u32; 2], t: u32, attentive: bool) -> bool {
        if self.leave == 0.0 {
            return true;
        }
        let v = uniform(draw(key, t, Purpose::Attention, 0)[0]);
        if attentive {
            v > self.leave
        } else {
            v <= self.back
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
        mad(self.smear, human, self.scale * h)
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
            horizon: 1,
            noise: 0.0,
            leave: 0.0,
            back: 0.0,
            ln_p: 0.0,
            fade: 0.0,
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
            assert_eq!(tr.feedback([1, 2], t, true, 0.64, 0.6, 0.5), 0.0);
            assert_eq!(tr.feedback([1, 2], t, true, 0.7, 0.6, 0.5), 1.0);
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
            assert_eq!(trainer(0.0, 1.0).feedback(key, t, true, 1.0, 0.9, 0.5), 0.0);
            // Closer to the target: correct is +1.
            assert_eq!(trainer(1.0, 1.0).feedback(key, t, true, 1.0, 0.9, 0.5), 1.0);
            assert_eq!(
                trainer(1.0, 0.0).feedback(key, t, true, 1.0, 0.9, 0.5),
                -1.0
            );
            // A tie is −1.
            assert_eq!(
                trainer(1.0, 1.0).feedback(key, t, true, 1.0, 1.0, 0.5),
                -1.0
            );
        }
    }

    #[test]
    fn rates_match_the_probabilities() {
        let tr = trainer(0.3, 0.8);
        let (mut given, mut right) = (0, 0);
        for t in 0..20_000 {
            let h = tr.feedback([9, 9], t, true, 1.0, 0.9, 0.5);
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
    fn hindsight_reaches_back_k_steps_and_before_step_0_to_theta_0() {
        // θ_0 = 0.25 and θ_j = j after: step t moves the arm to t + 1.
        let theta = |j: i64| if j <= 0 { 0.25 } else { j as f32 };
        let mut memory = Memory::new(theta(0));
        for t in 0..200u32 {
            for k in [1, 2, 5, 63] {
                let want = theta(i64::from(t) + 1 - i64::from(k));
                assert_eq!(memory.before(k, t, theta(t.into())), want, "t {t}, k {k}");
            }
            memory.moved_on(t, theta(i64::from(t) + 1), &[0.0; PENDING], true);
        }
    }

    #[test]
    fn the_attention_chain_has_its_share_and_its_mean_spells() {
        let (on, off) = (20.0f64, 5.0f64);
        let tr = Trainer {
            leave: (1.0 / on) as f32,
            back: (1.0 / off) as f32,
            ..trainer(1.0, 1.0)
        };
        let (steps, key) = (400_000u32, [7, 8]);
        let (mut attentive, mut share) = (true, 0u32);
        let (mut spells, mut lengths, mut run) = ([0u32; 2], [0u32; 2], 0u32);
        for t in 0..steps {
            share += u32::from(attentive);
            run += 1;
            let next = tr.attend(key, t, attentive);
            if next != attentive {
                spells[usize::from(attentive)] += 1;
                lengths[usize::from(attentive)] += run;
                run = 0;
            }
            attentive = next;
        }
        let share = f64::from(share) / f64::from(steps);
        let want = on / (on + off);
        assert!((share - want).abs() < 0.01, "share {share}, want {want}");
        let mean = |i: usize| f64::from(lengths[i]) / f64::from(spells[i]);
        assert!((mean(1) - on).abs() < 0.05 * on, "on spells {}", mean(1));
        assert!((mean(0) - off).abs() < 0.05 * off, "off spells {}", mean(0));
        // An inattentive trainer says nothing, whatever the draws.
        for t in 0..1000 {
            assert_eq!(tr.feedback(key, t, false, 1.0, 0.9, 0.5), 0.0);
        }
    }

    #[test]
    fn a_tiring_trainer_speaks_at_p_times_two_to_the_minus_t_over_t() {
        let (p, half) = (0.8f32, 5_000.0f64);
        let tr = Trainer {
            ln_p: ln(p),
            fade: (std::f64::consts::LN_2 / half) as f32,
            ..trainer(p, 1.0)
        };
        // Rates over windows of 2 000 steps, keys varied, against the curve.
        for start in [0u32, 5_000, 10_000, 20_000] {
            let (mut given, mut n) = (0u32, 0u32);
            let mut want = 0.0;
            for key in 0..20u32 {
                for t in start..start + 2_000 {
                    given += u32::from(tr.speaks([key, 3], t));
                    n += 1;
                    want += f64::from(p) * (-(f64::from(t)) / half).exp2();
                }
            }
            let (rate, want) = (f64::from(given) / f64::from(n), want / f64::from(n));
            assert!(
                (rate - want).abs() < 0.01,
                "from {start}: rate {rate}, want {want}"
            );
        }
        // At t = 0 it is the untired trainer, and P = 0 never speaks.
        let fresh = trainer(p, 1.0);
        for key in 0..2_000u32 {
            assert_eq!(tr.speaks([key, 1], 0), fresh.speaks([key, 1], 0));
        }
        let silent = Trainer {
            p_feedback: 0.0,
            ..tr
        };
        assert!((0..2_000).all(|t| !silent.speaks([1, 1], t)));
    }

    #[test]
    fn a_noisy_trainer_believes_plus_one_with_probability_sigma_of_delta_over_tau() {
        let tau = 0.02f32;
        let tr = Trainer {
            noise: tau,
            ..trainer(1.0, 1.0)
        };
        for delta in [-0.05f32, -0.01, 0.0, 0.005, 0.02, 0.06] {
            let (after, before) = (0.5, 0.5 + delta);
            let n = 40_000u32;
            let plus: u32 = (0..n)
                .map(|t| u32::from(tr.believed([4, 4], t, after, before) == 1.0))
                .sum();
            let rate = f64::from(plus) / f64::from(n);
            let d = f64::from(before - after);
            let want = 1.0 / (1.0 + (-d / f64::from(tau)).exp());
            assert!(
                (rate - want).abs() < 0.01,
                "Δ {delta}: rate {rate}, want {want}"
            );
        }
        // τ = 0: the sign, a tie −1.
        let exact = trainer(1.0, 1.0);
        assert_eq!(exact.believed([4, 4], 0, 0.4, 0.5), 1.0);
        assert_eq!(exact.believed([4, 4], 0, 0.5, 0.5), -1.0);
    }

    #[test]
    fn smearing_decays_geometrically() {
        let tr = trainer(1.0, 1.0);
        assert_eq!(tr.smear(0.0, 1.0), 1.0);
        assert_eq!(tr.smear(1.0, 0.0), 0.5);
        assert_eq!(tr.smear(0.5, -1.0), -0.75);
    }
}
