//! MODEL.md §1: the self-mirrored elbow tracking task of a simulated Nao.

use super::fused::mad;
use super::params::Params;

crate::twin::twin_struct! {
    /// The task's constants for one trial.
    pub struct Task {
        pub theta_lo: f32,
        pub theta_hi: f32,
        pub center: f32,
        pub amplitude: f32,
        pub period: f32,
        pub action_clip: f32,
        pub error_threshold: f32,
    }
}

impl Task {
    pub fn new(p: &Params) -> Task {
        Task {
            theta_lo: p.theta_lo,
            theta_hi: p.theta_hi,
            center: 0.5 * (p.theta_lo + p.theta_hi),
            amplitude: p.amplitude,
            period: p.period,
            action_clip: p.action_clip,
            error_threshold: p.error_threshold,
        }
    }

    /// θ*(t) = c + A·sin(2π t / P). The phase is reduced to [−½, ½] first so that
    /// sin is evaluated where every backend is accurate (WGSL bounds its error
    /// only on [−π, π]); mathematically the same function.
    pub fn target(&self, t: u32) -> f32 {
        let cycles = t as f32 / self.period;
        // floor(x + ½) rather than round(): WGSL's round() breaks ties to even.
        let phase = cycles - (cycles + 0.5).floor();
        mad(
            self.amplitude,
            (std::f32::consts::TAU * phase).sin(),
            self.center,
        )
    }

    /// θ_{t+1} = clamp(θ_t + clip(a, −clip, clip), θ_lo, θ_hi).
    pub fn step(&self, theta: f32, action: f32) -> f32 {
        let displacement = action.clamp(-self.action_clip, self.action_clip);
        (theta + displacement).clamp(self.theta_lo, self.theta_hi)
    }

    /// r_{t+1} = 1 if e < Δθ_max, else −e / (θ_hi − θ_lo).
    pub fn reward(&self, error: f32) -> f32 {
        if error < self.error_threshold {
            1.0
        } else {
            -error / (self.theta_hi - self.theta_lo)
        }
    }

    /// The mean tracking error e_{t+1} over the steps t in [from, to) of an
    /// arm held still at `theta`: what doing nothing scores there.
    pub fn still_error(&self, theta: f32, from: u32, to: u32) -> f64 {
        let sum: f64 = (from..to)
            .map(|t| f64::from((theta - self.target(t + 1)).abs()))
            .sum();
        sum / f64::from(to - from)
    }

    /// A joint angle mapped to [0, 1] over the joint's range.
    pub fn normalize(&self, theta: f32) -> f32 {
        (theta - self.theta_lo) / (self.theta_hi - self.theta_lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_is_a_sine_around_the_center() {
        let task = Task::new(&Params::default());
        assert!((task.target(0) - task.center).abs() < 1e-6);
        assert!((task.target(50) - (task.center + 0.6)).abs() < 1e-6);
        assert!((task.target(150) - (task.center - 0.6)).abs() < 1e-6);
        assert!((task.target(1_000_050) - task.target(50)).abs() < 1e-5);
    }

    #[test]
    fn step_clips_the_action_and_clamps_the_joint() {
        let task = Task::new(&Params::default());
        assert_eq!(task.step(1.0, 5.0), 1.1);
        assert_eq!(task.step(1.0, -0.05), 0.95);
        assert_eq!(task.step(1.5, 0.1), task.theta_hi);
        assert_eq!(task.step(0.05, -0.1), task.theta_lo);
    }

    #[test]
    fn reward_is_one_inside_the_threshold() {
        let task = Task::new(&Params::default());
        assert_eq!(task.reward(0.05), 1.0);
        assert!((task.reward(0.3) + 0.3 / (1.5446 - 0.0349)).abs() < 1e-7);
    }
}
