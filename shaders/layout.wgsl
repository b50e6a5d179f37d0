// The kernels' override constants; the buffers' structs are generated from
// their Rust twins (src/backend/twin.rs) ahead of every module.

// Invocations per workgroup; one workgroup steps one trial.
override WORKGROUP: u32 = 64u;
// For a test: the first trial of each window stops its dispatch at this step,
// as an adapter that cuts dispatches short would. Never, by default.
override CUT_SHORT: u32 = 0xffffffffu;

fn trial_key(p: TrialParams) -> vec2<u32> {
    return vec2<u32>(p.key[0], p.key[1]);
}

