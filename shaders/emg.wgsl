// MODEL.md §2: the simulated EMG and its reduction; mirrors src/model/emg.rs.
// The calibration itself is computed on the CPU and arrives in TrialParams.

fn emg_posture(p: TrialParams, t: u32) -> f32 {
    return clamp(task_normalize(p, task_target(p, t + p.emg.lead)), 0.0, 1.0);
}

fn emg_advance(p: TrialParams, smoothed: ptr<function, array<f32, CHANNELS>>, u: f32, t: u32, purpose: u32) {
    var env: array<f32, CHANNELS>;
    for (var c = 0u; c < CHANNELS; c++) {
        env[c] = p.emg.tone + p.emg.gain_flex[c] * u + p.emg.gain_ext[c] * (1.0 - u);
    }
    for (var j = 0u; j < p.emg.samples_per_step; j++) {
        for (var half = 0u; half < 2u; half++) {
            let z = normal4(draw(trial_key(p), t, purpose, 2u * j + half));
            for (var k = 0u; k < 4u; k++) {
                let c = 4u * half + k;
                let s = env[c] * z[k];
                (*smoothed)[c] += p.emg.beta * (abs(s) - (*smoothed)[c]);
            }
        }
    }
}

fn emg_project(p: TrialParams, smoothed: array<f32, CHANNELS>) -> f32 {
    var y = 0.0;
    for (var c = 0u; c < CHANNELS; c++) {
        y += p.calibration.pc[c] * (smoothed[c] - p.calibration.mean[c]);
    }
    return y;
}

fn emg_observe(p: TrialParams, smoothed: array<f32, CHANNELS>) -> f32 {
    let span = p.calibration.y_max - p.calibration.y_min;
    if (span <= 0.0) {
        return 0.0;
    }
    return clamp((emg_project(p, smoothed) - p.calibration.y_min) / span, 0.0, 1.0);
}
