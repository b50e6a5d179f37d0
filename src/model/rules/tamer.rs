//! TRAINERS.md §B `tamer`: a learned model Ĥ(s, a) = (uᵀx(s))·â of the
//! human's reward, added to the reward. Each feature keeps its weight u;
//! the trial keeps a window of the recent steps each feedback may be about,
//! and credits each of them in turn. Mirrored by shaders/rules/tamer.wgsl,
//! slot for slot (the dense kernel's workgroup sharing the updates).

use super::Rule;
use crate::model::feedback::Trainer;
use crate::model::fused::mad;
use crate::model::learn;
use crate::model::params::{Params, MAX_LATENESS};
use crate::model::Model;

/// Slots of the window: one per step of the longest delay TAMER may credit
/// (`tamer_window`'s hi ≤ 63), and the current step.
pub const WINDOW: usize = MAX_LATENESS as usize + 1;

super::constants! {
    pub struct Tamer {
        /// The window [lo, hi] of delays a feedback may be about (small
        /// integers, exact as the f32s the kernels get them as).
        pub lo: u32,
        pub hi: u32,
        /// β.
        pub scale: f32,
        /// α_T·c with α_T = alpha_tamer / m and c = 1/(hi − lo + 1).
        pub rate: f32,
    }
}

impl Rule for Tamer {
    const NAME: &'static str = "tamer";
    /// The window: per slot k mod `WINDOW`, s_k and â_k.
    const HEAD: usize = 3 * WINDOW;
    /// u.
    const WIDTH: usize = 1;
    const WEIGHTS: usize = 1;
    /// uᵀx(s_t).
    const READS: bool = true;

    fn wgsl_constants() -> String {
        format!("const WINDOW: u32 = {WINDOW}u;\n")
    }

    fn new(p: &Params, m: f32) -> Tamer {
        let [lo, hi] = [p.tamer_window[0], p.tamer_window[1]];
        Tamer {
            lo,
            hi,
            scale: p.feedback_scale,
            rate: p.alpha_tamer / m / (hi - lo + 1) as f32,
        }
    }

    fn validate(p: &Params) -> Result<(), (&'static str, String)> {
        match p.tamer_window[..] {
            [lo, hi] if lo > hi => Err((
                "tamer_window",
                format!("[{lo}, {hi}] starts after it ends; give [lo, hi] with lo ≤ hi"),
            )),
            [_, _] => Ok(()),
            _ => Err((
                "tamer_window",
                format!(
                    "must be a pair [lo, hi] of delays in steps, got {} values",
                    p.tamer_window.len()
                ),
            )),
        }
    }

    /// Each feedback is credited to every step of the window.
    fn credited_steps(&self) -> u32 {
        let [lo, hi] = [self.lo, self.hi];
        hi - lo + 1
    }

    /// Slot 0 starts with s_0.
    fn start(&self, window: &mut [f32], s0: [f32; 2]) {
        window[..2].copy_from_slice(&s0);
    }

    /// Ĥ(s_t, a_t) = (uᵀx(s_t))·â_t.
    #[inline(always)]
    fn shaping(&self, _: &Trainer, _: f32, _: f32, u_x: f32, applied: f32) -> [f32; 2] {
        [0.0, estimate(u_x, applied)]
    }

    /// â_t, stored before step t's feedback is credited (it may be about step t).
    #[inline(always)]
    fn act(&self, window: &mut [f32], t: u32, applied: f32) {
        window[3 * (t as usize % WINDOW) + 2] = applied;
    }

    /// The feedback credited, then s_{t+1} stored: its slot held step
    /// t + 1 − WINDOW, the oldest the window may credit.
    #[inline(always)]
    fn after(
        &self,
        model: &Model,
        own: &mut [f32],
        t: u32,
        feedback: f32,
        s_next: [f32; 2],
        room: &mut [u32],
    ) {
        let (window, u) = own.split_at_mut(Self::HEAD);
        if feedback != 0.0 {
            self.credit(model, window, t, feedback, room, u);
        }
        let k = 3 * ((t + 1) as usize % WINDOW);
        window[k..k + 3].copy_from_slice(&[s_next[0], s_next[1], 0.0]);
    }
}

/// Ĥ(s, a) = (uᵀx(s))·â.
#[inline(always)]
pub fn estimate(u_x: f32, applied: f32) -> f32 {
    u_x * applied
}

impl Tamer {
    /// u's step at every feature of s_k, for feedback h credited to step k:
    /// α_T·c·(β·h − Ĥ(s_k, a_k))·â_k.
    #[inline(always)]
    pub fn step_of(&self, h: f32, estimate: f32, applied: f32) -> f32 {
        self.rate * mad(self.scale, h, -estimate) * applied
    }

    /// Credits feedback `h`, received after step t, to each step k = t − hi,
    /// …, t − lo that exists, in that order: u ← u + α_T·c·(β·h −
    /// Ĥ(s_k, a_k))·â_k·x(s_k), Ĥ with u as the previous k left it. `u` is
    /// one entry per feature; `features` is room for the active features of one s.
    #[inline(always)]
    pub fn credit(
        &self,
        model: &Model,
        window: &[f32],
        t: u32,
        h: f32,
        features: &mut [u32],
        u: &mut [f32],
    ) {
        let [lo, hi] = [self.lo, self.hi];
        if t < lo {
            return;
        }
        for k in t.saturating_sub(hi)..=t - lo {
            let at = 3 * (k as usize % WINDOW);
            let [s0, s1, applied] = [window[at], window[at + 1], window[at + 2]];
            model.layout.active_features([s0, s1], features);
            let mut u_x = 0.0f32;
            for &i in features.iter() {
                u_x += u[i as usize];
            }
            let step = self.step_of(h, estimate(u_x, applied), applied);
            for &i in features.iter() {
                let ui = &mut u[i as usize];
                *ui = learn::weight(*ui, step, 1.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::rules::AnyRule;

    /// A trial of one tiling of a 3 × 3 grid and the bias (m = 2), with `p`
    /// otherwise, and its rule.
    fn tiny(p: Params) -> (Model, Tamer) {
        let model = Model::new(
            &Params {
                feedback_model: "tamer",
                tile_resolutions: vec![2],
                tilings: 1,
                ..p
            },
            1,
        );
        let AnyRule::Tamer(tamer) = model.agent.rule.clone() else {
            unreachable!("a TAMER trial")
        };
        (model, tamer)
    }

    #[test]
    fn one_credit_by_hand() {
        // A 3 × 3 grid of one tiling and the bias: m = 2, so α_T = 0.1 / 2,
        // and the window [1, 2] gives each step c = 1/2.
        let (model, tamer) = tiny(Params {
            tamer_window: vec![1, 2],
            ..Params::default()
        });
        let layout = &model.layout;
        assert_eq!(tamer.rate, 0.1 / 2.0 / 2.0);
        let tile = |s: [f32; 2]| {
            let mut f = [0u32; 2];
            layout.active_features(s, &mut f);
            f
        };
        let s = [[0.1, 0.9], [0.1, 0.1], [0.9, 0.1], [0.9, 0.9]];
        let mut own = model.agent.rule.start(layout.features, s[0]);
        for (t, applied) in [(0u32, 0.3f32), (1, 0.5), (2, -1.0), (3, 0.7)] {
            tamer.act(&mut own, t, applied);
            if t < 3 {
                // No feedback yet: only s_{t+1} is stored.
                tamer.after(&model, &mut own, t, 0.0, s[t as usize + 1], &mut [0; 2]);
            }
        }
        let (window, u) = own.split_at_mut(Tamer::HEAD);
        assert!(u.iter().all(|&x| x == 0.0));
        let mut room = [0u32; 2];
        // Feedback +1 after step 3, about steps 1 and 2 (not 0, not 3).
        tamer.credit(&model, window, 3, 1.0, &mut room, u);
        let bias = layout.features - 1;
        // k = 1: Ĥ = 0, so u moves by 0.025·(1 − 0)·0.5 = 0.0125 at s_1's tile and the bias.
        // k = 2: Ĥ = (0 + 0.0125)·(−1) = −0.0125, so u moves by
        //        0.025·(1 + 0.0125)·(−1) = −0.0253125 at s_2's tile and the bias.
        let close = |a: f32, b: f32| assert!((a - b).abs() < 1e-8, "{a} vs {b}");
        close(u[tile(s[1])[0] as usize], 0.0125);
        close(u[tile(s[2])[0] as usize], -0.0253125);
        close(u[bias], 0.0125 - 0.0253125);
        assert_eq!(u[tile(s[0])[0] as usize], 0.0);
        assert_eq!(u[tile(s[3])[0] as usize], 0.0);
        // Before step lo, nothing is credited.
        let mut none = vec![0.0f32; layout.features];
        tamer.credit(&model, window, 0, 1.0, &mut room, &mut none);
        assert!(none.iter().all(|&x| x == 0.0));
    }

    #[test]
    fn the_window_credits_only_steps_that_exist() {
        let (model, tamer) = tiny(Params {
            tamer_window: vec![0, 63],
            alpha_tamer: 0.5,
            ..Params::default()
        });
        let layout = &model.layout;
        let mut own = model.agent.rule.start(layout.features, [0.1, 0.1]);
        tamer.act(&mut own, 0, 1.0);
        let (window, u) = own.split_at_mut(Tamer::HEAD);
        // At step 0 only step 0 exists: one update of 0.5/2/64·1·1 at its features.
        tamer.credit(&model, window, 0, 1.0, &mut [0u32; 2], u);
        let moved: Vec<f32> = u.iter().copied().filter(|&x| x != 0.0).collect();
        assert_eq!(moved, [tamer.rate; 2]);
    }
}
