//! The lazy kernel's cost model (`hfsweep bench --cost`): per trial-step,
//! each phase of `step_trial` (shaders/lazy.wgsl) as lane-instructions,
//! 32-byte sectors from device memory and the share of a warp's lanes at
//! work, counted statically from the kernel's loops for a batch's shape and
//! from how its active sets move (measured by stepping one of its trials on
//! the CPU); then the throughput that the published limits of three GPUs
//! allow. No hardware GPU has run the kernel: the first run of
//! `scripts/gpu-check` on one tests the model.

use crate::backend::lazy::Lazy;
use crate::backend::trial::Stepper;
use crate::model::Model;

/// Lane-instructions of the kernel's units, counted by hand from the WGSL
/// (an add, a multiply, a compare, a select, a load or a store of one word
/// each; a 32-bit division or remainder by a runtime value 20).
mod unit {
    /// `philox4x32_10`: ten rounds of two `mulhilo` (18 with one factor a
    /// constant: 4 multiplies, 7 masks and shifts, 6 adds, the low word) and 8 more.
    pub const PHILOX: f64 = 10.0 * (2.0 * 18.0 + 8.0);
    /// `normal_pair`: two `uniform01`, `ln_poly`, a square root and `sin_cos_pi`.
    pub const NORMAL_PAIR: f64 = 6.0 + 24.0 + 4.0 + 34.0;
    /// `tiles_next`: two compares and selects, the feature's sum, the walk's
    /// counters; `tiles_from` (two floors, two divisions and two
    /// remainders) once every T features.
    pub const TILE: f64 = 16.0;
    pub const TILE_RESOLUTION: f64 = 4.0 * 20.0 + 16.0;
    /// A record: its address and six words (not its padding); a store adds
    /// `is_finite` of three weights.
    pub const RECORD_LOAD: f64 = 9.0;
    pub const RECORD_STORE: f64 = 9.0 + 9.0;
    /// A loop's counter, compare and branch.
    pub const LOOP: f64 = 3.0;
}

/// A record is 32 bytes, aligned, and a ring slot's sums 16: one 32-byte
/// sector each, read at random.
const RECORD_SECTORS: f64 = 1.0;
const SUMS_BYTES: f64 = 16.0;
/// Lanes in a warp, on all three GPUs.
const WARP: f64 = 32.0;

/// What the cost of a batch's step depends on.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Active features m, tilings T, K, EMG samples a step.
    pub m: f64,
    pub tilings: f64,
    pub follow: f64,
    pub samples: f64,
    /// Floats of the rule's slot per feature, and whether it reads s_t's.
    pub width: f64,
    pub reads: bool,
    pub p_feedback: f64,
    /// `Rule::credited_steps`: the steps each feedback is credited to.
    pub credits: f64,
    /// Per step, the shares of m: s_t's features idle for 2 to K steps
    /// (the catch-up reads their ring slot) and idle
    /// for longer (settled: no catch-up), together those new to s_t; and
    /// s_{t−K}'s still idle since (the settle's branch, and its stores).
    pub idle: f64,
    pub asleep: f64,
    pub settled: f64,
    /// The share of s_{t−K}'s features that s_{t−K+1} has too, in the same
    /// tiling: the settle skips them without reading their records.
    pub skipped: f64,
    /// Per step, the ring slots read (`held_sums`): by a catch-up pass over s_t (the policy's, and
    /// the update's again) and by V(s_{t+1})'s pass. A pass reads a slot
    /// when a feature's differs from the one it read last.
    pub slots_now: f64,
    pub slots_next: f64,
}

impl Shape {
    /// The share of s_t's features new to it each step.
    pub fn fresh(&self) -> f64 {
        self.idle + self.asleep
    }

    /// The shape of `model`'s trials followed K = `follow` steps, with the
    /// moves of its active sets measured over `steps` steps on the CPU.
    pub fn measure(model: &Model, follow: u32, steps: u32) -> Shape {
        let m = model.layout.active;
        let k = follow as usize;
        let mut lazy = Lazy::following(model, follow);
        // Each feature's last active step and the one before, and every
        // step's active set.
        let mut last = vec![usize::MAX; model.layout.features];
        let mut before = vec![usize::MAX; model.layout.features];
        let (mut slots_now, mut slots_next) = (0usize, 0usize);
        let mut sets: Vec<Vec<u32>> = vec![lazy.active().to_vec()];
        let (mut idle, mut asleep, mut counted) = (0usize, 0usize, 0usize);
        let (mut settled, mut skipped, mut settling) = (0usize, 0usize, 0usize);
        for &i in &sets[0] {
            last[i as usize] = 0;
        }
        for t in 0..steps as usize {
            if lazy.step(model, t as u32).is_none() {
                break;
            }
            // Step t's settle sees s_t active at t, and s_{t−K}'s features
            // last active then.
            if t >= k {
                settled += sets[t - k]
                    .iter()
                    .filter(|&&i| last[i as usize] == t - k)
                    .count();
                skipped += sets[t - k]
                    .iter()
                    .zip(&sets[t - k + 1])
                    .filter(|(a, b)| a == b)
                    .count();
                settling += 1;
            }
            // s_{t+1}'s features by the steps since each was last active.
            let next = lazy.active().to_vec();
            // V(s_{t+1}) sees the records as of before step t's update, the
            // next step's catch-ups as of after it.
            slots_next += ring_reads(&next, t, k, |i| match last[i] {
                at if at == t => before[i],
                at => at,
            });
            slots_now += ring_reads(&next, t + 1, k, |i| last[i]);
            for &i in &next {
                match last[i as usize] {
                    at if at == t => {}
                    at if live(at, t + 1, k) => idle += 1,
                    _ => asleep += 1,
                }
            }
            for &i in &next {
                before[i as usize] = last[i as usize];
                last[i as usize] = t + 1;
            }
            sets.push(next);
            counted += 1;
        }
        let mean = |n: usize, steps: usize| n as f64 / steps.max(1) as f64;
        let per_step = |n: usize, steps: usize| mean(n, steps) / m as f64;
        let p_feedback = f64::from(model.trainer.p_feedback);
        Shape {
            m: m as f64,
            tilings: f64::from(model.layout.tilings),
            follow: f64::from(follow),
            samples: f64::from(model.emg.samples_per_step),
            width: model.agent.rule.shape()[1] as f64,
            reads: model.agent.rule.reads(),
            p_feedback,
            credits: f64::from(model.agent.rule.credited_steps()),
            idle: per_step(idle, counted),
            asleep: per_step(asleep, counted),
            settled: per_step(settled, settling),
            skipped: per_step(skipped, settling),
            slots_now: mean(slots_now, counted),
            slots_next: mean(slots_next, counted),
        }
    }
}

/// Whether a feature last active at step `at` still has a live trace at
/// step `t`'s passes (since ≠ 0): it was active, and not yet settled.
fn live(at: usize, t: usize, k: usize) -> bool {
    at != usize::MAX && t - at <= k
}

/// The ring slots a pass of step `t` over `features` reads (`held_sums`),
/// a feature's last active step before `t` being `active(i)`: none for one
/// active at t − 1 (its sums are empty), never active or settled (since =
/// 0), or whose slot the pass read last.
fn ring_reads(features: &[u32], t: usize, k: usize, active: impl Fn(usize) -> usize) -> usize {
    let mut held = None;
    let mut reads = 0;
    for &i in features {
        let at = active(i as usize);
        if live(at, t, k) && at + 1 != t && held != Some(at) {
            held = Some(at);
            reads += 1;
        }
    }
    reads
}

/// One phase of a step, per trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Phase {
    /// The kernel's function (`step_trial` calls them in this order).
    pub name: &'static str,
    pub instructions: f64,
    /// 32-byte sectors from device memory.
    pub sectors: f64,
    /// The share of the lanes a warp issues for that are at work.
    pub lanes: f64,
}

/// The share of lanes at work in a branch that a lane takes with
/// probability `q`, independently: the warp runs it when any lane does.
fn branch_lanes(q: f64) -> f64 {
    if q <= 0.0 {
        return 1.0;
    }
    q / (1.0 - (1.0 - q).powf(WARP))
}

/// A phase of a uniform part of `base` instructions and a branch of
/// `body` instructions that each lane takes with probability `q`.
fn phase(name: &'static str, base: f64, body: f64, q: f64, sectors: f64) -> Phase {
    branches(name, base, &[(body, q)], sectors)
}

/// ... and of several branches, each `(body, q)`.
fn branches(name: &'static str, base: f64, bodies: &[(f64, f64)], sectors: f64) -> Phase {
    let work = base + bodies.iter().map(|(b, q)| b * q).sum::<f64>();
    let issued = base
        + bodies
            .iter()
            .map(|(b, q)| b * q / branch_lanes(*q))
            .sum::<f64>();
    Phase {
        name,
        instructions: work,
        sectors,
        // A phase that issues nothing idles no lane.
        lanes: if issued > 0.0 { work / issued } else { 1.0 },
    }
}

/// The phases of one step of a trial of `shape`, in `step_trial`'s order.
/// Every load and store of a record is counted as its sectors from device
/// memory: with thousands of trials resident, each trial's records outlive
/// their stay in the L2 cache between two touches (see `Assumptions`).
pub fn phases(s: &Shape) -> Vec<Phase> {
    use unit::*;
    let m = s.m;
    let slot = 2.0 * s.width + if s.width > 0.0 { 4.0 } else { 2.0 };
    let record = RECORD_SECTORS;
    // A ring slot read at random; the powers are a batch's few shared
    // tables, in the cache (see `Assumptions`).
    let ring = RECORD_SECTORS;
    // The rule's slot, a word or two of `floats`: a sector a touch.
    let own = if s.width > 0.0 { 1.0 } else { 0.0 };
    // s_{t+1}'s m indices, written in order (the passes over s_t walk its
    // tiles again).
    let indices = m * 4.0 / 32.0;
    let tile = TILE + TILE_RESOLUTION / s.tilings;
    // The catch-up, in the policy and again in the update (neither stores
    // it): the ring's sums held or read (`held_sums`) and the decays'
    // powers, the weights, the rule's idle slot.
    let catch_up = 4.0 + 8.0 + 8.0 + 6.0 + slot;
    let caught = 1.0 - s.asleep;
    let policy =
        m * (tile + RECORD_LOAD + slot + 2.0 + 3.0 + LOOP) + if s.reads { 4.0 * m } else { 0.0 };
    let next = m * (tile + 2.0 + RECORD_LOAD + 4.0 + 5.0 + 3.0 + LOOP);
    let update = m * (tile + RECORD_LOAD + 8.0 + 2.0 * slot + RECORD_STORE + LOOP);
    let idle = s.follow * (5.0 + 8.0 + 2.0 + 3.0 + LOOP);
    let credit = credit(s.m, tile);
    let flat = |name, instructions, sectors| phase(name, instructions, 0.0, 0.0, sectors);
    // The slots a pass reads (`held_sums`).
    let held = |slots: f64| slots * ring;
    vec![
        phase(
            "policy",
            policy,
            m * catch_up,
            caught,
            m * (record + own) + held(s.slots_now),
        ),
        phase(
            "transition",
            transition(s) - PHILOX,
            PHILOX,
            s.p_feedback,
            0.0,
        ),
        flat(
            "next_value",
            next,
            m * record + held(s.slots_next) + indices,
        ),
        flat("learn_update", 40.0, 0.0),
        flat("record_step", 60.0, 0.0),
        phase(
            "update_active",
            update,
            m * catch_up,
            caught,
            m * (2.0 * record + 2.0 * own) + held(s.slots_now),
        ),
        // The ring's K sums, 16 bytes each, read and written in order.
        flat("update_idle", idle, 2.0 * s.follow * SUMS_BYTES / 32.0),
        settle(s, tile, slot, own),
        phase(
            "rule_after",
            0.0,
            s.credits * credit,
            s.p_feedback.min(1.0),
            s.p_feedback * s.credits * 3.0 * m * own,
        ),
        // Slot t + 1's sums and s.
        flat("next_step", 16.0, 2.0),
    ]
}

/// The settle: s_{t−K}'s walk and s_{t−K+1}'s beside it; the records of
/// the features not skipped; the stores of those still idle.
fn settle(s: &Shape, tile: f64, slot: f64, own: f64) -> Phase {
    use unit::*;
    let (m, record) = (s.m, RECORD_SECTORS);
    let unskipped = 1.0 - s.skipped;
    branches(
        "settle",
        m * (2.0 * tile + 2.0 + LOOP),
        &[
            (m * (RECORD_LOAD + 2.0), unskipped),
            (m * (6.0 + 2.0 * slot + RECORD_STORE), s.settled),
        ],
        // The slot's sums and s, the next slot's s, then the records.
        3.0 + m * unskipped * record + m * s.settled * (record + 2.0 * own),
    )
}

/// §4.2, §1, §5, §2: the policy's draw, the EMG's 2 blocks and 8 channels
/// a sample, the trainer's draws (the second when it speaks), the rest.
fn transition(s: &Shape) -> f64 {
    use unit::*;
    let draws = 1.0 + 2.0 * s.samples + 1.0;
    draws * PHILOX + (1.0 + 4.0 * s.samples) * NORMAL_PAIR + s.samples * 8.0 * 5.0 + 150.0
}

/// One credited step's instructions: a walk of its m features summing
/// their slots, and one updating them.
fn credit(m: f64, tile: f64) -> f64 {
    m * (tile + 2.0 + 3.0) + m * (tile + 2.0 + 4.0 + unit::LOOP) + 20.0
}

/// A GPU's published limits.
#[derive(Clone, Copy, Debug)]
pub struct Device {
    pub name: &'static str,
    pub sms: f64,
    /// Boost clock, GHz.
    pub clock: f64,
    /// Device memory bandwidth, bytes a second.
    pub bandwidth: f64,
    /// 32-bit registers a multiprocessor.
    pub registers: f64,
}

/// NVIDIA's data sheets: H100 SXM5 80 GB, A100 SXM4 80 GB, GeForce RTX 4090.
pub const DEVICES: [Device; 3] = [
    Device {
        name: "H100 SXM5",
        sms: 132.0,
        clock: 1.98,
        bandwidth: 3.35e12,
        registers: 65536.0,
    },
    Device {
        name: "A100 SXM4",
        sms: 108.0,
        clock: 1.41,
        bandwidth: 2.04e12,
        registers: 65536.0,
    },
    Device {
        name: "RTX 4090",
        sms: 128.0,
        clock: 2.52,
        bandwidth: 1.008e12,
        registers: 65536.0,
    },
];

/// What the prediction assumes, printed with it.
pub mod assumptions {
    /// Lane-instructions a multiprocessor issues a clock: four schedulers,
    /// one warp-instruction each, at the phase's share of lanes at work.
    pub const ISSUE: f64 = 4.0 * 32.0;
    /// The share of the peak issue rate reached: the loads' latency hidden
    /// by the warps resident, the integer multiplies at half rate.
    pub const ISSUE_EFFICIENCY: f64 = 0.5;
    /// The share of the memory's bandwidth random 32-byte sectors reach.
    pub const SECTOR_EFFICIENCY: f64 = 0.6;
    /// Registers a thread (the kernel holds a trial's 320-byte state,
    /// partly in local memory): residents a multiprocessor = registers / this.
    pub const REGISTERS: f64 = 96.0;
}

/// The throughput a device allows, trial-steps a second.
#[derive(Clone, Copy, Debug)]
pub struct Prediction {
    pub issue: f64,
    pub memory: f64,
    /// Trials resident at once.
    pub resident: f64,
}

impl Prediction {
    pub fn rate(&self) -> f64 {
        self.issue.min(self.memory)
    }
}

/// Lane-instructions the warps issue a step, idle lanes included.
fn issued(phases: &[Phase]) -> f64 {
    phases.iter().map(|p| p.instructions / p.lanes).sum()
}

/// Bytes a step moves from device memory.
fn bytes(phases: &[Phase]) -> f64 {
    32.0 * phases.iter().map(|p| p.sectors).sum::<f64>()
}

pub fn predict(phases: &[Phase], d: &Device) -> Prediction {
    use assumptions::*;
    Prediction {
        issue: d.sms * ISSUE * d.clock * 1e9 * ISSUE_EFFICIENCY / issued(phases),
        memory: d.bandwidth * SECTOR_EFFICIENCY / bytes(phases),
        resident: d.sms * (d.registers / REGISTERS).min(2048.0),
    }
}

/// The model for `shape`, named `what`: its phases, their totals, what the
/// kernel holds, and each device's bounds with the assumptions.
pub fn report(what: &str, shape: &Shape) -> String {
    use assumptions::*;
    use std::fmt::Write as _;
    let phases = phases(shape);
    let mut s = format!(
        "the lazy kernel's cost per trial-step, {what} (m = {}, K = {}, {} EMG samples); per step, of s_t's features {:.1} % new to it ({:.1} % idle 2 to K steps, {:.1} % longer), of s_{{t−K}}'s {:.1} % settled and {:.1} % skipped (active at t − K + 1); ring slots read a pass: {:.1} over s_t, {:.1} over s_{{t+1}}:\n",
        shape.m,
        shape.follow,
        shape.samples,
        100.0 * shape.fresh(),
        100.0 * shape.idle,
        100.0 * shape.asleep,
        100.0 * shape.settled,
        100.0 * shape.skipped,
        shape.slots_now,
        shape.slots_next
    );
    let _ = writeln!(
        s,
        "  {:<14} {:>13} {:>10} {:>14}",
        "phase", "instructions", "bytes", "lanes at work"
    );
    for p in &phases {
        let _ = writeln!(
            s,
            "  {:<14} {:>13.0} {:>10.0} {:>14.2}",
            p.name,
            p.instructions,
            32.0 * p.sectors,
            p.lanes
        );
    }
    let work: f64 = phases.iter().map(|p| p.instructions).sum();
    let _ = writeln!(
        s,
        "  {:<14} {:>13.0} {:>10.0} {:>14.2}",
        "step",
        work,
        bytes(&phases),
        work / issued(&phases)
    );
    let _ = writeln!(
        s,
        "  a workgroup: no workgroup memory and no barrier in a step (one a dispatch); registers are unknown until a hardware build (assumed {REGISTERS})"
    );
    let _ = writeln!(
        s,
        "  {:<10} {:>14} {:>14} {:>12} {:>9}",
        "device", "issue bound", "memory bound", "predicted", "resident"
    );
    for d in &DEVICES {
        let p = predict(&phases, d);
        let _ = writeln!(
            s,
            "  {:<10} {:>14.2e} {:>14.2e} {:>12.2e} {:>9.0}",
            d.name,
            p.issue,
            p.memory,
            p.rate(),
            p.resident
        );
    }
    let _ = write!(
        s,
        "  assuming: {ISSUE} lane-instructions a multiprocessor a clock at {ISSUE_EFFICIENCY} of peak; random 32-byte sectors at {SECTOR_EFFICIENCY} of the memory's bandwidth; every record and ring touch from device memory, since with the resident trials above each trial's share of the L2 cache is a few hundred bytes; the powers, a table per set of decays that a batch's trials share (one here), from the cache"
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scalar helpers `step_trial` calls that the model counts in the
    /// phases beside them (`learn_update`'s and `record_step`'s figures;
    /// `ring_s` loads s_t once a dispatch).
    const HELPERS: [&str; 9] = [
        "ring_s",
        "atomicAdd",
        "rule_traces",
        "agent_sigma",
        "is_finite",
        "td_error",
        "rule_step",
        "rule_act",
        "select",
    ];

    /// The functions `step_trial`'s body calls, in the order written.
    fn calls_of_step_trial() -> Vec<String> {
        let src = crate::backend::gpu::LAZY_ENTRIES.source;
        let body = &src[src.find("fn step_trial(").expect("step_trial")..];
        let body = &body[body.find('{').unwrap()..body.find("\n}\n").unwrap()];
        let code: String = body
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect::<Vec<_>>()
            .join("\n");
        let mut calls = Vec::new();
        let mut word = String::new();
        for c in code.chars() {
            if c.is_alphanumeric() || c == '_' {
                word.push(c);
                continue;
            }
            if c == '(' && !word.is_empty() && !word.chars().next().unwrap().is_ascii_digit() {
                calls.push(word.clone());
            }
            word.clear();
        }
        calls
    }

    fn bench_shape() -> Shape {
        crate::bench::cost_shape(1000, "reward", crate::backend::lazy::DEFAULT_CUTOFF)
    }

    #[test]
    fn the_model_has_a_phase_for_every_pass_the_kernel_makes_in_its_order() {
        let shape = bench_shape();
        let names: Vec<&str> = phases(&shape).iter().map(|p| p.name).collect();
        let calls = calls_of_step_trial();
        let passes: Vec<&str> = calls
            .iter()
            .map(String::as_str)
            .filter(|c| names.contains(c))
            .collect();
        // td_error(…, next_value(…), …) is written around next_value.
        assert_eq!(passes, names, "step_trial calls {calls:?}");
        for c in &calls {
            assert!(
                names.contains(&c.as_str()) || HELPERS.contains(&c.as_str()),
                "step_trial calls {c}, which the cost model does not count"
            );
        }
    }

    #[test]
    fn a_reward_step_keeps_at_least_half_the_lanes_at_work_in_every_phase() {
        let shape = bench_shape();
        assert_eq!(shape.m, 101.0);
        assert!(shape.fresh() > 0.0 && shape.fresh() < 1.0, "{shape:?}");
        assert!(shape.settled > 0.0 && shape.settled < 1.0, "{shape:?}");
        for p in phases(&shape) {
            assert!(p.lanes >= 0.5 && p.lanes <= 1.0, "{p:?}");
            assert!(p.instructions >= 0.0 && p.sectors >= 0.0, "{p:?}");
        }
    }

    #[test]
    fn a_pass_reads_a_ring_slot_where_a_features_differs_from_the_last_read() {
        let k = 4;
        // Step 9: last active at 8 (held), never, at 3 (settled), then a run
        // at 6, one at 7, one at 6 again.
        let at = [8, usize::MAX, 3, 6, 6, 7, 8, 6];
        let features: Vec<u32> = (0..at.len() as u32).collect();
        assert_eq!(ring_reads(&features, 9, k, |i| at[i]), 3);
        assert_eq!(ring_reads(&features[..5], 9, k, |i| at[i]), 1);
        assert!(bench_shape().slots_now < bench_shape().idle * bench_shape().m);
    }

    #[test]
    fn a_branch_keeps_its_lanes_at_work_as_often_as_one_lane_takes_it_over_any() {
        assert_eq!(branch_lanes(0.0), 1.0);
        assert_eq!(branch_lanes(1.0), 1.0);
        // A branch one lane in 32 takes on average runs 0.64 of the time.
        let q = 1.0 / 32.0;
        assert!((branch_lanes(q) - q / (1.0 - (1.0 - q).powi(32))).abs() < 1e-12);
        assert!(branch_lanes(q) < 0.05);
        // Feedback on every step: each lane's draw is at work.
        let every = phase("x", 100.0, 50.0, 1.0, 0.0);
        assert_eq!((every.instructions, every.lanes), (150.0, 1.0));
    }

    #[test]
    fn the_bounds_scale_with_the_devices_limits() {
        let p = phases(&bench_shape());
        let h100 = predict(&p, &DEVICES[0]);
        let a100 = predict(&p, &DEVICES[1]);
        let ratio = |a: f64, b: f64| (a / b - 1.0).abs() < 1e-9;
        assert!(ratio(h100.memory / a100.memory, 3.35 / 2.04));
        assert!(ratio(
            h100.issue / a100.issue,
            (132.0 * 1.98) / (108.0 * 1.41)
        ));
        assert_eq!(h100.rate(), h100.issue.min(h100.memory));
    }
}
