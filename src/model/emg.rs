//! MODEL.md §2: the simulated EMG, its filtering, and the per-trial PCA calibration.

use super::fused::mad;
use super::params::Params;
use super::rng::{normals, Purpose};
use super::task::Task;
use nalgebra::{SMatrix, SVector};

/// C: channels of the armband. Channels 0–3 are flexors, 4–7 extensors.
pub const CHANNELS: usize = 8;

crate::twin::twin_struct! {
    /// The signal's constants for one trial.
    pub struct Emg {
        /// g_c^f, each channel's gain on the flexor drive f = u.
        pub gain_flex: [f32; CHANNELS],
        /// g_c^x, each channel's gain on the extensor drive x = 1 − u.
        pub gain_ext: [f32; CHANNELS],
        pub tone: f32,
        pub beta: f32,
        pub samples_per_step: u32,
        pub lead: u32,
    }
}

impl Emg {
    pub fn new(p: &Params) -> Emg {
        let mut gain_flex = [p.emg_crosstalk; CHANNELS];
        let mut gain_ext = [p.emg_crosstalk; CHANNELS];
        for (k, &g) in p.emg_gains.iter().enumerate() {
            gain_flex[k] = g;
            gain_ext[4 + k] = g;
        }
        Emg {
            gain_flex,
            gain_ext,
            tone: p.emg_tone,
            beta: p.emg_beta,
            samples_per_step: p.samples_per_step,
            lead: p.emg_lead,
        }
    }

    /// u(t) = (θ*(t + L) − θ_lo) / (θ_hi − θ_lo), the intended posture, held to [0, 1]
    /// (it leaves that range only when the amplitude exceeds half the joint's range).
    pub fn posture(&self, task: &Task, t: u32) -> f32 {
        task.normalize(task.target(t + self.lead)).clamp(0.0, 1.0)
    }

    /// env_c = tone + g_c^f·u + g_c^x·(1 − u).
    pub fn envelopes(&self, u: f32) -> [f32; CHANNELS] {
        std::array::from_fn(|c| {
            mad(
                self.gain_ext[c],
                1.0 - u,
                mad(self.gain_flex[c], u, self.tone),
            )
        })
    }

    /// One control step of signal: S raw samples per channel s = env_c·z, rectified
    /// and folded into the moving average m_c ← m_c + β(|s| − m_c). Sample j of
    /// channel c uses normal number 8j + c of the step's draws; each Philox block
    /// gives four.
    #[inline(always)]
    pub fn advance(
        &self,
        smoothed: &mut [f32; CHANNELS],
        u: f32,
        key: [u32; 2],
        t: u32,
        purpose: Purpose,
    ) {
        let env = self.envelopes(u);
        let mut fold = |z: &[f32]| {
            for c in 0..CHANNELS {
                let s = env[c] * z[c];
                smoothed[c] = mad(self.beta, s.abs() - smoothed[c], smoothed[c]);
            }
        };
        // Two samples (four Philox blocks) at a time: the generator's lanes.
        let pairs = self.samples_per_step / 2;
        for j in 0..pairs {
            let z = normals::<4, 16>(key, t, purpose, 4 * j);
            fold(&z[..CHANNELS]);
            fold(&z[CHANNELS..]);
        }
        if self.samples_per_step % 2 == 1 {
            fold(&normals::<2, 8>(key, t, purpose, 4 * pairs));
        }
    }
}

crate::twin::twin_struct! {
    /// The calibration of one trial's dimensional reduction: the first principal
    /// component `pc` of the smoothed channels, their mean, and the projection's
    /// range over the calibration run.
    #[derive(PartialEq)]
    pub struct Calibration {
        pub pc: [f32; CHANNELS],
        pub mean: [f32; CHANNELS],
        pub y_min: f32,
        pub y_max: f32,
    }
}

impl Calibration {
    /// Records `steps` steps of the signal while the human mirrors the left arm
    /// (its own noise, purpose `Calibration`), and reduces them. The covariance
    /// and its eigendecomposition are computed in f64 on the CPU; the result is
    /// stored in f32 and handed to every backend as data.
    #[inline(always)]
    pub fn record(task: &Task, emg: &Emg, key: [u32; 2], steps: u32) -> Calibration {
        let mut smoothed = [0.0f32; CHANNELS];
        let mut rows = Vec::with_capacity(steps as usize);
        for t in 0..steps {
            emg.advance(
                &mut smoothed,
                emg.posture(task, t),
                key,
                t,
                Purpose::Calibration,
            );
            rows.push(smoothed);
        }
        let n = rows.len() as f64;
        let mut mean = SVector::<f64, CHANNELS>::zeros();
        for r in &rows {
            mean += SVector::from_fn(|c, _| f64::from(r[c]));
        }
        mean /= n;
        let mut cov = SMatrix::<f64, CHANNELS, CHANNELS>::zeros();
        for r in &rows {
            let d = SVector::<f64, CHANNELS>::from_fn(|c, _| f64::from(r[c])) - mean;
            cov += d * d.transpose();
        }
        cov /= n;
        let eig = cov.symmetric_eigen();
        let top = eig.eigenvalues.imax();
        let mut pc: [f32; CHANNELS] = std::array::from_fn(|c| eig.eigenvectors[(c, top)] as f32);
        // The sign is chosen so that the component grows with flexion: p·g^f > 0.
        let along_flex: f32 = pc.iter().zip(&emg.gain_flex).map(|(p, g)| p * g).sum();
        if along_flex < 0.0 {
            pc.iter_mut().for_each(|p| *p = -*p);
        }
        let mut cal = Calibration {
            pc,
            mean: std::array::from_fn(|c| mean[c] as f32),
            y_min: 0.0,
            y_max: 0.0,
        };
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for r in &rows {
            let y = cal.project(r);
            lo = lo.min(y);
            hi = hi.max(y);
        }
        cal.y_min = lo;
        cal.y_max = hi;
        cal
    }

    /// p · (m − μ_m), summed channel by channel in order.
    pub fn project(&self, smoothed: &[f32; CHANNELS]) -> f32 {
        let mut y = 0.0f32;
        for c in 0..CHANNELS {
            y = mad(self.pc[c], smoothed[c] - self.mean[c], y);
        }
        y
    }

    /// y = clamp((p·(m − μ_m) − y_min) / (y_max − y_min), 0, 1). A flat calibration
    /// (y_max = y_min, only when the signal carries no posture) gives 0.
    pub fn observe(&self, smoothed: &[f32; CHANNELS]) -> f32 {
        let span = self.y_max - self.y_min;
        if span <= 0.0 {
            return 0.0;
        }
        ((self.project(smoothed) - self.y_min) / span).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (Task, Emg) {
        let p = Params::default();
        (Task::new(&p), Emg::new(&p))
    }

    #[test]
    fn envelopes_follow_the_drives() {
        let (_, emg) = setup();
        let flexed = emg.envelopes(1.0);
        assert!((flexed[0] - 1.05).abs() < 1e-6);
        assert!((flexed[3] - 0.45).abs() < 1e-6);
        assert!((flexed[4] - 0.15).abs() < 1e-6);
        let extended = emg.envelopes(0.0);
        assert!((extended[0] - 0.15).abs() < 1e-6);
        assert!((extended[4] - 1.05).abs() < 1e-6);
        assert!((extended[7] - 0.45).abs() < 1e-6);
    }

    #[test]
    fn moving_average_tracks_the_rectified_envelope() {
        // E|env·z| = env·sqrt(2/π) for z ~ N(0, 1).
        let (_, emg) = setup();
        let mut m = [0.0f32; CHANNELS];
        let mut sum = [0.0f64; CHANNELS];
        for t in 0..4000 {
            emg.advance(&mut m, 1.0, [3, 4], t, Purpose::Emg);
            if t >= 100 {
                for c in 0..CHANNELS {
                    sum[c] += f64::from(m[c]);
                }
            }
        }
        let env = emg.envelopes(1.0);
        for c in 0..CHANNELS {
            let expect = f64::from(env[c]) * (2.0 / std::f64::consts::PI).sqrt();
            let got = sum[c] / 3900.0;
            assert!(
                (got / expect - 1.0).abs() < 0.03,
                "channel {c}: {got} vs {expect}"
            );
        }
    }

    #[test]
    fn calibration_orients_and_scales_the_component() {
        let (task, emg) = setup();
        let cal = Calibration::record(&task, &emg, [11, 12], 400);
        let norm: f32 = cal.pc.iter().map(|p| p * p).sum();
        assert!((norm - 1.0).abs() < 1e-5);
        let along: f32 = cal.pc.iter().zip(&emg.gain_flex).map(|(p, g)| p * g).sum();
        assert!(along > 0.0);
        // Flexor channels load positively, extensor channels negatively.
        assert!(cal.pc[0] > 0.0 && cal.pc[4] < 0.0, "{:?}", cal.pc);
        assert!(cal.y_min < cal.y_max);

        // The reduced signal follows the posture: high when flexed, low when extended.
        let mut m = [0.0f32; CHANNELS];
        let (mut flexed, mut extended) = (0.0, 0.0);
        for t in 0..200 {
            emg.advance(&mut m, 1.0, [5, 6], t, Purpose::Emg);
            flexed = cal.observe(&m);
        }
        for t in 200..400 {
            emg.advance(&mut m, 0.0, [5, 6], t, Purpose::Emg);
            extended = cal.observe(&m);
        }
        assert!((0.0..=1.0).contains(&flexed) && (0.0..=1.0).contains(&extended));
        assert!(
            flexed > 0.7 && extended < 0.3,
            "flexed {flexed}, extended {extended}"
        );
    }

    #[test]
    fn calibration_is_deterministic_per_key() {
        let (task, emg) = setup();
        assert_eq!(
            Calibration::record(&task, &emg, [1, 1], 50),
            Calibration::record(&task, &emg, [1, 1], 50)
        );
        assert_ne!(
            Calibration::record(&task, &emg, [1, 1], 50),
            Calibration::record(&task, &emg, [1, 2], 50)
        );
    }
}
