// How the invocations that share one trial work together, for the kernels
// that give a trial a whole workgroup (the dense kernel, the probes): the
// rules' `after` takes every TRIAL_LANES-th feature on each invocation, hands
// the first invocation's result to all (`trial_share`) and orders their
// storage writes before the next pass (`trial_sync`). The lazy kernel, one
// invocation a trial, defines the same three with one lane.

override TRIAL_LANES: u32 = WORKGROUP;

var<workgroup> wg_share: f32;

fn trial_share(x: f32, lid: u32) -> f32 {
    if (lid == 0u) {
        wg_share = x;
    }
    return workgroupUniformLoad(&wg_share);
}

fn trial_sync() {
    storageBarrier();
}

