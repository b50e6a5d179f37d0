//! MODEL.md in code, shared by every backend, one module per section.

pub mod agent;
pub mod emg;
pub mod failure;
pub mod feedback;
pub mod fused;
pub mod learn;
pub mod params;
pub mod record;
pub mod rng;
pub mod rules;
pub mod task;
pub mod tiles;

use agent::{applied, Agent};
use emg::{Calibration, Emg, CHANNELS};
use feedback::{Memory, Trainer, PENDING};
use params::Params;
use rng::Purpose;
use rules::Rule;
use task::Task;
use tiles::Layout;

/// Everything constant about one trial: its parameters in the form each
/// section reads them, its Philox key and its calibration.
#[derive(Clone, Debug)]
pub struct Model {
    pub task: Task,
    pub emg: Emg,
    pub calibration: Calibration,
    pub layout: Layout,
    pub agent: Agent,
    pub trainer: Trainer,
    pub key: [u32; 2],
    /// Whether the trial keeps its path and feedback (`record_feedback`).
    pub records: bool,
}

impl Model {
    /// Builds a trial's model; this records its calibration run (§2).
    #[inline(always)]
    pub fn new(p: &Params, seed: u64) -> Model {
        let task = Task::new(p);
        let emg = Emg::new(p);
        let key = rng::key_of(seed);
        let calibration = Calibration::record(&task, &emg, key, p.calibration_steps);
        let layout = Layout::new(&p.tile_resolutions, p.tilings);
        let agent = Agent::new(p, layout.active);
        Model {
            task,
            emg,
            calibration,
            layout,
            agent,
            trainer: Trainer::new(p),
            key,
            records: false,
        }
    }
}

impl Model {
    /// The model under `p`'s settings of the keys a population learns
    /// (`sweep::LEARNABLE`: the agent's step sizes and σ_min, the
    /// feedback's smear and scale): its agent and trainer made again from
    /// `p`, the rest, its calibration with it, kept.
    pub fn retuned(&self, p: &Params) -> Model {
        Model {
            agent: Agent::new(p, self.layout.active),
            trainer: Trainer::new(p),
            ..self.clone()
        }
    }
}

/// What follows the agent's policy at step t, the same for every CPU backend:
/// §4.2 the action, §1 the arm's move and reward, §5 the trainer's feedback
/// and what the trial's rule adds to the reward (TRAINERS.md §B), §2 the EMG of step t + 1,
/// and §3's input s_{t+1}.
pub struct Transition {
    pub action: f32,
    /// â_t: the applied displacement, normalised.
    pub applied: f32,
    /// θ_{t+1}.
    pub theta: f32,
    /// e_{t+1} = |θ_{t+1} − θ*(t+1)|.
    pub error: f32,
    /// r_{t+1}.
    pub mdp_reward: f32,
    /// The feedback given about step t's action, in {−1, 0, +1}.
    pub given: f32,
    /// h_{t+1}: the feedback received after step t (late feedback adds up).
    pub feedback: f32,
    /// H_{t+1}, the smeared feedback (0 for a rule that does not smear).
    pub human: f32,
    /// What the rule adds to the agent's reward.
    pub shaping: f32,
    /// The feedback on its way after step t.
    pub pending: [f32; PENDING],
    /// Whether the trainer was attentive at step t, and is at step t + 1.
    pub attended: bool,
    pub attentive: bool,
    pub smoothed: [f32; CHANNELS],
    /// s_{t+1} = (y, normalised θ_{t+1}).
    pub s: [f32; 2],
}

impl Model {
    /// Step `t` from θ_t, H_t, the trainer's memory and the EMG's
    /// averages, given the policy (μ, σ) at s_t and what `rule` reads of
    /// s_t (`Rule::READS`); their values after the step are in the
    /// transition, for the caller to keep if it is finite.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn transition<R: Rule>(
        &self,
        rule: &R,
        t: u32,
        theta: f32,
        human: f32,
        memory: &Memory,
        smoothed: &[f32; CHANNELS],
        mu: f32,
        sigma: f32,
        read: f32,
    ) -> Transition {
        let Model {
            task,
            emg,
            calibration,
            agent,
            trainer,
            key,
            ..
        } = self;
        // §4.2: act; §1: the arm moves and the MDP rewards.
        let action = agent.action(mu, sigma, *key, t);
        let theta_next = task.step(theta, action);
        let target_next = task.target(t + 1);
        let error = (theta_next - target_next).abs();
        let mdp_reward = task.reward(error);
        // §5: the human's feedback, on its way (TRAINERS.md §A), and what
        // the rule adds to the reward (§B).
        let before = memory.before(trainer.horizon, t, theta);
        let attended = memory.attentive;
        let given = trainer.feedback(*key, t, attended, before, theta_next, target_next);
        let mut pending = memory.pending;
        let feedback = trainer.receive(&mut pending, *key, t, given);
        let attentive = trainer.attend(*key, t, attended);
        let applied = applied(action, task.action_clip);
        let [human, shaping] = rule.shaping(trainer, human, feedback, read, applied);
        // §2, §3: s_{t+1} from the EMG samples of step t + 1 and the new angle.
        let mut smoothed = *smoothed;
        emg.advance(
            &mut smoothed,
            emg.posture(task, t + 1),
            *key,
            t + 1,
            Purpose::Emg,
        );
        Transition {
            action,
            applied,
            theta: theta_next,
            error,
            mdp_reward,
            given,
            feedback,
            human,
            shaping,
            pending,
            attended,
            attentive,
            s: [calibration.observe(&smoothed), task.normalize(theta_next)],
            smoothed,
        }
    }
}

/// What a trial knows before step 0 besides its zero vectors: θ_0 = c, the
/// EMG filtered over the samples of step 0, and the active features of s_0.
pub struct Start {
    pub theta: f32,
    pub smoothed: [f32; CHANNELS],
    /// s_0, the tile coder's input, and its active features.
    pub s: [f32; 2],
    pub active: Vec<u32>,
}

impl Start {
    pub fn new(model: &Model) -> Start {
        let (task, emg) = (&model.task, &model.emg);
        let mut smoothed = [0.0f32; CHANNELS];
        emg.advance(
            &mut smoothed,
            emg.posture(task, 0),
            model.key,
            0,
            Purpose::Emg,
        );
        let theta = task.center;
        let s = [model.calibration.observe(&smoothed), task.normalize(theta)];
        let mut active = vec![0u32; model.layout.active];
        model.layout.active_features(s, &mut active);
        Start {
            theta,
            smoothed,
            s,
            active,
        }
    }
}
