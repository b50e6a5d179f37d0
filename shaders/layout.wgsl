// The buffers' structs, byte for byte as src/backend/gpu/layout.rs writes them.

// Invocations per workgroup; one workgroup steps one trial.
override WORKGROUP: u32 = 64u;
// For a test: the first trial of each window stops its dispatch at this step,
// as an adapter that cuts dispatches short would. Never, by default.
override CUT_SHORT: u32 = 0xffffffffu;

struct Config {
    trials: u32,
    features: u32,
    active_count: u32,
    tilings: u32,
    resolutions: u32,
    t_begin: u32,
    t_end: u32,
    bin_steps: u32,
    final_from: u32,
    bins: u32,
    // The lazy kernel's K (steps a feature is followed) and ring slots.
    follow: u32,
    slots: u32,
    // Floats of each trial's share of `rule_state` (rules.wgsl).
    rule_stride: u32,
    resolution: array<u32, 64>,
    base: array<u32, 64>,
}

// Per trial, as src/backend/gpu/layout.rs writes it.
struct TrialParams {
    key0: u32,
    key1: u32,
    theta_lo: f32,
    theta_hi: f32,
    center: f32,
    amplitude: f32,
    period: f32,
    action_clip: f32,
    error_threshold: f32,
    gain_flex: array<f32, 8>,
    gain_ext: array<f32, 8>,
    emg_tone: f32,
    emg_beta: f32,
    samples_per_step: u32,
    emg_lead: u32,
    pc: array<f32, 8>,
    pc_mean: array<f32, 8>,
    y_min: f32,
    y_max: f32,
    gamma: f32,
    lambda_w: f32,
    critic_decay: f32,
    alpha_v: f32,
    alpha_mu: f32,
    alpha_sigma: f32,
    sigma_min: f32,
    p_feedback: f32,
    p_correct: f32,
    smear: f32,
    feedback_scale: f32,
    perception_threshold: f32,
    feedback_delay: u32,
    delay_jitter: u32,
    // TRAINERS.md §B: the trial's rule (RULE_*) and its constants, as the rule packs them.
    rule: u32,
    rule_params: array<f32, 4>,
}

struct TrialState {
    theta: f32,
    human: f32,
    smoothed: array<f32, 8>,
    steps_run: u32,
    // 1 once μ, σ or δ was non-finite: the trial stopped there.
    stopped: u32,
    // 1 once any weight was non-finite.
    weights_bad: u32,
    // Σ e_{t+1} over the last half, Kahan-compensated.
    final_sum: f32,
    final_comp: f32,
    pad: u32,
    // The feedback on its way (model/feedback.rs's ring).
    pending: array<f32, PENDING>,
}

fn trial_key(p: TrialParams) -> vec2<u32> {
    return vec2<u32>(p.key0, p.key1);
}

