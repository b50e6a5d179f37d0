// The kernels' override constants; the buffers' structs are generated from
// their Rust twins (src/backend/twin.rs) ahead of every module.

// Invocations per workgroup: the lazy kernel steps that many trials, the
// dense kernel one trial, a workgroup.
override WORKGROUP: u32 = 64u;
// For a test: the first trial of each window stops its dispatch at this step,
// as an adapter that cuts dispatches short would. Never, by default.
override CUT_SHORT: u32 = 0xffffffffu;

// A trial's share of the `floats` buffer, `config.float_stride` floats: its
// rule's own state (`rule_stride`), its trainer's past angles
// (`past_stride`), its bins (`bins` × BIN_FIELDS), then, where the batch
// records its feedback, its path (`path_stride`: θ_{t+1} and the sign given
// about step t, a step). One buffer keeps the kernels within WebGPU's
// default of 8 storage buffers.
fn own_at(trial: u32) -> u32 {
    return trial * config.float_stride;
}

fn past_at(trial: u32) -> u32 {
    return own_at(trial) + config.rule_stride;
}

fn bins_at(trial: u32) -> u32 {
    return past_at(trial) + config.past_stride;
}

fn path_at(trial: u32) -> u32 {
    return bins_at(trial) + config.bins * BIN_FIELDS;
}

fn trial_key(p: TrialParams) -> vec2<u32> {
    return vec2<u32>(p.key[0], p.key[1]);
}

