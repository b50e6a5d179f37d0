// What follows the policy at step t, as Model::transition computes it
// (src/model/mod.rs): §4.2 the action, §1 the move and reward, §5 the smeared
// feedback, §2 the EMG of step t + 1 and §3's input s_{t+1}. Then MODEL.md
// §6's record of the step. Both step kernels share these.

struct Transition {
    action: f32,
    applied: f32,
    theta: f32,
    error: f32,
    mdp_reward: f32,
    given: f32,
    feedback: f32,
    // Whether the trainer was attentive at step t, and is at step t + 1.
    attended: bool,
    attentive: bool,
    human: f32,
    shaping: f32,
    smoothed: array<f32, CHANNELS>,
    s: vec2<f32>,
}

// What the scalar stage leaves for the whole workgroup: h_{t+1} and s_{t+1}.
var<workgroup> wg_feedback: f32;
var<workgroup> wg_s_next: vec2<f32>;

// The feedback on its way moves in `st`; the caller keeps it only if the
// step is finite. `read` is what the rule reads of s_t (`rule_read`).
fn transition(p: TrialParams, trial: u32, t: u32, st: ptr<function, TrialState>, mu: f32, sigma: f32, read: f32) -> Transition {
    var tr: Transition;
    // §4.2: act; §1: the arm moves and the MDP rewards.
    tr.action = agent_action(p, mu, sigma, t);
    tr.theta = task_step(p, (*st).theta, tr.action);
    let target_next = task_target(p, t + 1u);
    tr.error = abs(tr.theta - target_next);
    tr.mdp_reward = task_reward(p, tr.error);
    // §5: the human's feedback, on its way (TRAINERS.md §A), and what the
    // rule adds to the reward (§B).
    let before = trainer_before(p, trial, t, (*st).theta);
    tr.attended = (*st).attentive != 0u;
    tr.given = trainer_feedback(p, t, tr.attended, before, tr.theta, target_next);
    tr.feedback = trainer_receive(p, st, t, tr.given);
    tr.attentive = trainer_attend(p, t, tr.attended);
    tr.applied = agent_applied(p, tr.action);
    let shaping = rule_shaping(p, (*st).human, tr.feedback, read, tr.applied);
    tr.human = shaping.x;
    tr.shaping = shaping.y;
    // §2, §3: s_{t+1}.
    var smoothed = (*st).smoothed;
    emg_advance(p, &smoothed, emg_posture(p, t + 1u), t + 1u, PURPOSE_EMG);
    tr.smoothed = smoothed;
    tr.s = vec2<f32>(emg_observe(p, tr.smoothed), task_normalize(p, tr.theta));
    return tr;
}

// §6: the step's bin sums (one per column of model/record.rs's outcomes
// table, placed by the BIN_ constants generated from it), the final error's
// compensated sum, and the trial's scalars moved to step t + 1.
fn record_step(p: TrialParams, trial: u32, t: u32, st: ptr<function, TrialState>, tr: Transition, sigma: f32) {
    let b = bins_at(trial) + (t / config.bin_steps) * BIN_FIELDS;
    floats[b + BIN_TRACKING_ERROR] += tr.error;
    floats[b + BIN_MDP_REWARD] += tr.mdp_reward;
    floats[b + BIN_HUMAN_REWARD] += tr.shaping;
    floats[b + BIN_FEEDBACK_COUNT] += select(0.0, 1.0, tr.given != 0.0);
    floats[b + BIN_FEEDBACK_RECEIVED] += tr.feedback;
    floats[b + BIN_SIGMA] += sigma;
    floats[b + BIN_ATTENTIVE] += select(0.0, 1.0, tr.attended);
    floats[b + BIN_STEPS] += 1.0;
    if (config.path_stride != 0u) {
        let q = path_at(trial) + 2u * t;
        floats[q] = tr.theta;
        floats[q + 1u] = tr.given;
    }
    if (t >= config.final_from) {
        let y = tr.error - (*st).final_comp;
        let sum = (*st).final_sum + y;
        (*st).final_comp = (sum - (*st).final_sum) - y;
        (*st).final_sum = sum;
    }
    (*st).theta = tr.theta;
    trainer_remember(p, trial, t, tr.theta);
    (*st).attentive = select(0u, 1u, tr.attentive);
    (*st).human = tr.human;
    (*st).smoothed = tr.smoothed;
    (*st).steps_run = t + 1u;
}
