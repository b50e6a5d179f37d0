// Both step kernels: TAMER's window in the `window` buffer, per trial
// WINDOW slots (src/model/tamer.rs's Window, slot for slot), and what the
// scalar stage leaves for the whole workgroup: h_{t+1} and s_{t+1}.

var<workgroup> wg_feedback: f32;
var<workgroup> wg_s_next: vec2<f32>;

fn window_index(trial: u32, k: u32) -> u32 {
    return trial * WINDOW + k % WINDOW;
}

fn tamer_seen(trial: u32, k: u32) -> Seen {
    return window[window_index(trial, k)];
}

// â_t, before step t's feedback is credited.
fn tamer_act(trial: u32, t: u32, applied: f32) {
    window[window_index(trial, t)].applied = applied;
}

// s_{t+1}, after: its slot held the oldest step the window may credit.
fn tamer_observe(trial: u32, t: u32, s: vec2<f32>) {
    window[window_index(trial, t + 1u)] = Seen(s.x, s.y, 0.0);
}
