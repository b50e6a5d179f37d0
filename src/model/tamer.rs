//! TRAINERS.md §B `tamer`: the recent steps each feedback may be about, and
//! how u learns from it. Every CPU backend calls `credit`; shaders/tamer.wgsl
//! is its mirror, slot for slot, with a workgroup sharing the updates.

use super::learn;
use super::params::MAX_LATENESS;
use super::Model;

/// Slots of the window: one per step of the longest delay TAMER may credit
/// (`tamer_window`'s hi ≤ 63), and the current step.
pub const WINDOW: usize = MAX_LATENESS as usize + 1;

/// Per slot k mod `WINDOW`: s_k and â_k. Slot t + 1's s is written at the end
/// of step t, and its â at step t + 1, so slot 0 starts with s_0.
#[derive(Clone, Debug)]
pub struct Window {
    pub seen: Vec<[f32; 3]>,
}

impl Window {
    pub fn new(s0: [f32; 2]) -> Window {
        let mut seen = vec![[0.0; 3]; WINDOW];
        seen[0] = [s0[0], s0[1], 0.0];
        Window { seen }
    }

    /// â_t, stored before step t's feedback is credited (it may be about step t).
    #[inline(always)]
    pub fn act(&mut self, t: u32, applied: f32) {
        self.seen[t as usize % WINDOW][2] = applied;
    }

    /// s_{t+1}, stored after step t's feedback was credited: its slot held
    /// step t + 1 − WINDOW, the oldest the window may credit.
    #[inline(always)]
    pub fn observe(&mut self, t: u32, s: [f32; 2]) {
        self.seen[(t + 1) as usize % WINDOW] = [s[0], s[1], 0.0];
    }
}

/// Credits feedback `h`, received after step t, to each step k = t − hi, …,
/// t − lo that exists, in that order: u ← u + α_T·c·(β·h − Ĥ(s_k, a_k))·â_k·x(s_k),
/// Ĥ with u as the previous k left it. `u` is one entry per feature, its u
/// reached through `at`; `features` is room for the active features of one s.
#[inline(always)]
pub fn credit<T>(
    model: &Model,
    window: &Window,
    t: u32,
    h: f32,
    features: &mut [u32],
    u: &mut [T],
    at: impl Fn(&mut T) -> &mut f32,
) {
    let (agent, layout) = (&model.agent, &model.layout);
    let [lo, hi] = agent.tamer_window;
    if t < lo {
        return;
    }
    for k in t.saturating_sub(hi)..=t - lo {
        let [s0, s1, applied] = window.seen[k as usize % WINDOW];
        layout.active_features([s0, s1], features);
        let mut u_x = 0.0f32;
        for &i in features.iter() {
            u_x += *at(&mut u[i as usize]);
        }
        let step = learn::tamer_step(agent, h, learn::tamer_estimate(u_x, applied), applied);
        for &i in features.iter() {
            let ui = at(&mut u[i as usize]);
            *ui = learn::weight(*ui, step, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Params;

    /// A trial of one tiling of a 3 × 3 grid and the bias (m = 2), with `p` otherwise.
    fn tiny(p: Params) -> Model {
        Model::new(
            &Params {
                tile_resolutions: vec![2],
                tilings: 1,
                ..p
            },
            1,
        )
    }

    #[test]
    fn one_credit_by_hand() {
        // A 3 × 3 grid of one tiling and the bias: m = 2, so α_T = 0.1 / 2,
        // and the window [1, 2] gives each step c = 1/2.
        let model = tiny(Params {
            feedback_model: "tamer",
            tamer_window: vec![1, 2],
            ..Params::default()
        });
        let (agent, layout) = (&model.agent, &model.layout);
        assert_eq!(agent.tamer_rate, 0.1 / 2.0 / 2.0);
        let tile = |s: [f32; 2]| {
            let mut f = [0u32; 2];
            layout.active_features(s, &mut f);
            f
        };
        let s = [[0.1, 0.9], [0.1, 0.1], [0.9, 0.1], [0.9, 0.9]];
        let mut window = Window::new(s[0]);
        for (t, applied) in [(0u32, 0.3f32), (1, 0.5), (2, -1.0), (3, 0.7)] {
            window.act(t, applied);
            if t < 3 {
                window.observe(t, s[t as usize + 1]);
            }
        }
        let mut u = vec![0.0f32; layout.features];
        let mut room = [0u32; 2];
        // Feedback +1 after step 3, about steps 1 and 2 (not 0, not 3).
        credit(&model, &window, 3, 1.0, &mut room, &mut u, |u| u);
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
        credit(&model, &window, 0, 1.0, &mut room, &mut none, |u| u);
        assert!(none.iter().all(|&x| x == 0.0));
    }

    #[test]
    fn the_window_credits_only_steps_that_exist() {
        let model = tiny(Params {
            feedback_model: "tamer",
            tamer_window: vec![0, 63],
            alpha_tamer: 0.5,
            ..Params::default()
        });
        let (agent, layout) = (&model.agent, &model.layout);
        let mut window = Window::new([0.1, 0.1]);
        window.act(0, 1.0);
        let mut u = vec![0.0f32; layout.features];
        // At step 0 only step 0 exists: one update of 0.5/2/64·1·1 at its features.
        credit(&model, &window, 0, 1.0, &mut [0u32; 2], &mut u, |u| u);
        let moved: Vec<f32> = u.iter().copied().filter(|&x| x != 0.0).collect();
        assert_eq!(moved, [agent.tamer_rate; 2]);
    }
}
