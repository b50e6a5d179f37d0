//! Each shader stage (shaders/*.wgsl, through shaders/probe.wgsl) against its
//! CPU mirror in src/model/, on inputs drawn at random. Integer results
//! (Philox words, uniforms, tile indices, feedback) must be bit-identical;
//! float results agree within WGSL's error bounds on exp, log, sin and cos.

use hfsweep::backend::gpu::probe::{Cases, Probe, Probed};
use hfsweep::model::rng::{normal4, philox4x32_10, uniform, Purpose};
use hfsweep::model::rules::{Rule, Visit};
use hfsweep::model::Model;
use hfsweep::sweep::Sweep;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

mod common;

/// Trials from every cell of the smoke sweep: different P(feedback),
/// P(correct) and smear side by side.
fn models() -> Vec<Model> {
    let s = Sweep::load(Path::new("sweeps/smoke.toml")).unwrap();
    s.trials.iter().step_by(3).map(|t| s.model(t)).collect()
}

fn probe(entry: &str, models: &[Model], input: &[u32], cases: usize, out: usize) -> Option<Probed> {
    let g = common::gpu(None)?;
    let p = Probe::new(&g).unwrap();
    Some(
        p.run(entry, models, input, Cases::PerInvocation(cases), out)
            .unwrap(),
    )
}

fn f(word: u32) -> f32 {
    f32::from_bits(word)
}

/// |gpu − cpu| ≤ tol·max(1, |cpu|), with the case named on failure.
fn close(what: &str, case: usize, gpu: f32, cpu: f32, tol: f32) {
    assert!(
        (gpu - cpu).abs() <= tol * cpu.abs().max(1.0),
        "{what}, case {case}: gpu {gpu} vs cpu {cpu}"
    );
}

const CASES: usize = 1 << 16;

#[test]
fn philox_uniforms_and_normals_match_the_cpu() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut input = Vec::with_capacity(6 * CASES);
    // Counters and keys at the edges of u32, then at random.
    for edge in [0u32, 1, 0x7FFF_FFFF, 0x8000_0000, 0xFFFF_FFFE, 0xFFFF_FFFF] {
        input.extend([edge; 6]);
    }
    while input.len() < 6 * CASES {
        input.push(rng.random());
    }
    let Some(out) = probe("probe_rng", &models()[..1], &input, CASES, 12) else {
        return;
    };
    let mut worst = 0f32;
    for (i, (c, o)) in input.chunks(6).zip(out.output.chunks(12)).enumerate() {
        let w = philox4x32_10([c[2], c[3], c[4], c[5]], [c[0], c[1]]);
        assert_eq!(&o[..4], &w, "Philox block, case {i}: counter {c:?}");
        for k in 0..4 {
            assert_eq!(
                f(o[4 + k]).to_bits(),
                uniform(w[k]).to_bits(),
                "uniform, case {i}"
            );
        }
        for (k, z) in normal4(w).into_iter().enumerate() {
            // The same polynomials on both sides (not WGSL's log, sin, cos):
            // only FMA contraction may move the last bits.
            close("normal", i, f(o[8 + k]), z, 1e-6);
            worst = worst.max((f(o[8 + k]) - z).abs());
        }
    }
    eprintln!(
        "normals: largest difference {worst:e} over {} draws",
        4 * CASES
    );
}

#[test]
fn the_task_matches_the_cpu() {
    let models = models();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut input = Vec::new();
    for i in 0..CASES {
        let m = &models[i % models.len()].task;
        input.extend([
            (i % models.len()) as u32,
            rng.random_range(0..2_000_000),
            rng.random_range(m.theta_lo..=m.theta_hi).to_bits(),
            rng.random_range(-0.5f32..0.5).to_bits(),
            rng.random_range(0f32..2.0).to_bits(),
        ]);
    }
    let Some(out) = probe("probe_task", &models, &input, CASES, 4) else {
        return;
    };
    for (i, (c, o)) in input.chunks(5).zip(out.output.chunks(4)).enumerate() {
        let task = &models[c[0] as usize].task;
        close("θ*", i, f(o[0]), task.target(c[1]), 1e-5);
        assert_eq!(f(o[1]), task.step(f(c[2]), f(c[3])), "θ', case {i}");
        assert_eq!(f(o[2]), task.reward(f(c[4])), "r, case {i}");
        assert_eq!(f(o[3]), task.normalize(f(c[2])), "normalised θ, case {i}");
    }
}

#[test]
fn the_emg_matches_the_cpu() {
    let models = models();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let cases = CASES / 8;
    let mut input = Vec::new();
    for i in 0..cases {
        input.push((i % models.len()) as u32);
        input.push(rng.random_range(0..2_000_000));
        input.extend((0..8).map(|_| rng.random_range(0f32..2.0).to_bits()));
    }
    let Some(out) = probe("probe_emg", &models, &input, cases, 10) else {
        return;
    };
    for (i, (c, o)) in input.chunks(10).zip(out.output.chunks(10)).enumerate() {
        let m = &models[c[0] as usize];
        let u = m.emg.posture(&m.task, c[1]);
        close("u", i, f(o[0]), u, 1e-5);
        let mut smoothed: [f32; 8] = std::array::from_fn(|k| f(c[2 + k]));
        m.emg.advance(&mut smoothed, u, m.key, c[1], Purpose::Emg);
        for k in 0..8 {
            close("m_c", i, f(o[1 + k]), smoothed[k], 1e-4);
        }
        close("y", i, f(o[9]), m.calibration.observe(&smoothed), 1e-3);
    }
}

#[test]
fn the_tiles_match_the_cpu_exactly() {
    let models = models();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut input = Vec::new();
    let edges = [0.0f32, 1.0, 0.5, 0.2, 1.0 - f32::EPSILON];
    for i in 0..CASES {
        let s = |rng: &mut ChaCha8Rng, k: usize| match i {
            _ if i < edges.len() * edges.len() => edges[if k == 0 { i / 5 } else { i % 5 }],
            _ => rng.random_range(0f32..=1.0),
        };
        let (s0, s1) = (s(&mut rng, 0), s(&mut rng, 1));
        input.extend([0, s0.to_bits(), s1.to_bits()]);
    }
    let Some(out) = probe("probe_tiles", &models[..1], &input, CASES, 0) else {
        return;
    };
    let layout = &models[0].layout;
    let mut cpu = vec![0u32; layout.active];
    for (i, (c, gpu)) in input
        .chunks(3)
        .zip(out.active.chunks(layout.active))
        .enumerate()
    {
        layout.active_features([f(c[1]), f(c[2])], &mut cpu);
        assert_eq!(gpu, &cpu[..], "case {i}: s = ({}, {})", f(c[1]), f(c[2]));
    }
}

#[test]
fn the_trainer_matches_the_cpu_exactly() {
    // Every cell of these sweeps: on time and late, with jitter and a
    // threshold, hindsighted, noisy, inattentive and tiring.
    let mut models = models();
    let s = Sweep::load(Path::new("sweeps/trainers-smoke.toml")).unwrap();
    models.extend(s.trials.iter().step_by(4).map(|t| s.model(t)));
    // ... and every behaviour of TRAINERS.md §E.
    let s = Sweep::load(Path::new("sweeps/people-smoke.toml")).unwrap();
    models.extend(s.trials.iter().map(|t| s.model(t)));
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut input = Vec::new();
    for i in 0..CASES {
        input.push((i % models.len()) as u32);
        input.push(rng.random_range(0..2_000_000));
        // θ, θ′ and θ*′, the change of the error sometimes below 0.01.
        let theta: f32 = rng.random_range(-1.5..1.5);
        let step = if rng.random_bool(0.5) { 0.02 } else { 0.3 };
        input.extend(
            [
                theta,
                theta + rng.random_range(-step..step),
                rng.random_range(-1.5..1.5),
            ]
            .map(f32::to_bits),
        );
        input.push(rng.random_range(-3f32..3.0).to_bits());
        input.extend([rng.random::<u32>(), rng.random::<u32>()]);
    }
    let Some(out) = probe("probe_feedback", &models, &input, CASES, 7) else {
        return;
    };
    let (mut given, mut unseen, mut late) = (0, 0, 0);
    let (mut wandered, mut returned, mut noisy, mut tiring) = (0, 0, 0, 0);
    for (i, (c, o)) in input.chunks(8).zip(out.output.chunks(7)).enumerate() {
        let tr = &models[c[0] as usize].trainer;
        let key = models[c[0] as usize].key;
        let t = c[1];
        let h = tr.feedback(key, t, true, f(c[2]), f(c[3]), f(c[4]));
        assert_eq!(f(o[0]), h, "h, case {i}");
        assert_eq!(f(o[4]), 0.0, "h when inattentive, case {i}");
        let attend = [tr.attend(key, t, true), tr.attend(key, t, false)];
        assert_eq!([o[5] == 1, o[6] == 1], attend, "attention, case {i}");
        wandered += usize::from(!attend[0]);
        returned += usize::from(attend[1] && tr.leave > 0.0);
        noisy += usize::from(tr.noise > 0.0 && h != 0.0);
        tiring += usize::from(tr.fade > 0.0 && h != 0.0);
        close("H", i, f(o[1]), tr.smear(f(c[5]), h), 1e-6);
        assert_eq!(o[2], tr.lateness(key, t), "lateness, case {i}");
        let mut pending = [0.0; hfsweep::model::feedback::PENDING];
        let mut sum = 0.0f32;
        for k in 0..128u32 {
            let bit = |k: u32| (c[6 + ((k / 32) % 2) as usize] >> (k % 32)) & 1 != 0;
            let g = if bit(k) {
                if bit(k + 1) {
                    1.0
                } else {
                    -1.0
                }
            } else {
                0.0
            };
            sum += (k + 1) as f32 * tr.receive(&mut pending, key, t + k, g);
        }
        assert_eq!(f(o[3]), sum, "received, case {i}");
        given += usize::from(h != 0.0);
        let seen = tr.threshold == 0.0
            || ((f(c[3]) - f(c[4])).abs() - (f(c[2]) - f(c[4])).abs()).abs() >= tr.threshold;
        unseen += usize::from(!seen && tr.p_feedback > 0.0);
        late += usize::from(tr.lateness(key, t) > 0);
    }
    assert!(
        given > 0 && unseen > 0 && late > 0,
        "{given} given, {unseen} unseen, {late} late: the test tests too little"
    );
    assert!(
        wandered > 0 && returned > 0 && noisy > 0 && tiring > 0,
        "{wandered} wandered, {returned} returned, {noisy} noisy, {tiring} tiring: the test tests too little"
    );
}

#[test]
fn the_policy_matches_the_cpu() {
    let models = models();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut input = Vec::new();
    for i in 0..CASES {
        input.push((i % models.len()) as u32);
        input.push(rng.random_range(0..2_000_000));
        input.push(rng.random_range(-1f32..1.0).to_bits());
        input.push(rng.random_range(-8f32..2.0).to_bits());
    }
    let Some(out) = probe("probe_agent", &models, &input, CASES, 2) else {
        return;
    };
    for (i, (c, o)) in input.chunks(4).zip(out.output.chunks(2)).enumerate() {
        let m = &models[c[0] as usize];
        let sigma = m.agent.sigma(f(c[3]));
        close("σ", i, f(o[0]), sigma, 1e-5);
        close(
            "a",
            i,
            f(o[1]),
            m.agent.action(f(c[2]), sigma, m.key, c[1]),
            1e-4,
        );
    }
}

#[test]
fn the_learning_rule_matches_the_cpu() {
    use hfsweep::model::learn;
    let models = models();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut input = Vec::new();
    for i in 0..CASES {
        input.push((i % models.len()) as u32);
        let mut real = |lo: f32, hi: f32| rng.random_range(lo..hi).to_bits();
        let words = [
            real(0.0, 1.0),
            real(-1.0, 1.0),
            real(-5.0, 5.0),
            real(-5.0, 5.0),
            real(-1.0, 1.0),
            real(-1.0, 1.0),
            real(0.01, 1.0),
            if i % 2 == 0 { 1f32.to_bits() } else { 0 },
            real(0.0, 1.0),
            real(-2.0, 2.0),
            real(-3.0, 3.0),
        ];
        input.extend(words);
    }
    let Some(out) = probe("probe_learn", &models, &input, CASES, 7) else {
        return;
    };
    for (i, (c, o)) in input.chunks(12).zip(out.output.chunks(7)).enumerate() {
        let a = &models[c[0] as usize].agent;
        let delta = learn::td_error(f(c[1]), f(c[2]), a.gamma, f(c[3]), f(c[4]));
        let u = a.update(0.0, delta, f(c[5]), f(c[6]), f(c[7]));
        let x = f(c[8]);
        let e_v = learn::critic_trace(a.critic_decay, f(c[9]), x);
        let e_mu = learn::actor_trace(a.lambda_w, f(c[10]), u.deviation, x);
        let e_sigma = learn::actor_trace(a.lambda_w, f(c[10]), u.spread, x);
        let w = f(c[11]);
        let cpu = [
            delta,
            e_v,
            learn::weight(w, u.step_v, e_v),
            e_mu,
            learn::weight(w, u.step_mu, e_mu),
            e_sigma,
            learn::weight(w, u.step_sigma, e_sigma),
        ];
        // WGSL may fuse a multiply-add: a last-bit difference, no more.
        for (k, (&gpu, cpu)) in o.iter().zip(cpu).enumerate() {
            close(&format!("learn output {k}"), i, f(gpu), cpu, 1e-6);
        }
    }
}

/// Trials of every rule side by side, with one tile layout.
fn rule_models() -> Vec<Model> {
    let rules = hfsweep::model::rules::NAMES;
    let s = Sweep::parse(
        &format!(
            "name = 't'\nseed = 1\nsteps = 100\n[base]\ntile_resolutions = [3, 5]\ntilings = 4\n\
             p_feedback = 0.5\n[[group]]\nname = 'g'\nreplicates = 2\nfeedback_model = {rules:?}\n\
             [[group]]\nname = 'windows'\nfeedback_model = 'tamer'\nsmear = 0.5\n\
             tamer_window = [[0, 0], [3, 9], [7, 20], [0, 63]]\n"
        ),
        "t",
    )
    .unwrap();
    let models: Vec<Model> = s.trials.iter().map(|t| s.model(t)).collect();
    for &name in rules {
        assert!(
            models.iter().any(|m| m.agent.rule.name() == name),
            "the rules' probe has no trial of `{name}`"
        );
    }
    models
}

/// One case of `probe_rule` on the CPU: the input words after the trial's.
struct RuleTwin<'a> {
    model: &'a Model,
    c: &'a [u32],
}

impl Visit for RuleTwin<'_> {
    type Out = [f32; 14];

    fn visit<R: Rule>(self, rule: &R) -> [f32; 14] {
        let c = |k: usize| f(self.c[k]);
        let feedback = c(1);
        let shaping = rule.shaping(&self.model.trainer, c(0), feedback, c(2), c(3));
        let step = rule.step(feedback);
        let u = self.model.agent.update(step, c(4), c(5), c(6), c(7));
        let given = [c(9), c(10)];
        let (mut slot, mut w) = (given, [c(11), c(12)]);
        rule.learn(&mut slot[..R::WIDTH], &mut w, &u, c(8));
        let mut folded = [c(11), c(12), 0.0];
        rule.fold(&given[..R::WIDTH], c(13), &mut folded);
        let (mut idle, mut settled) = (given, given);
        rule.idle(&mut idle[..R::WIDTH], c(14));
        rule.settle(&mut settled[..R::WIDTH]);
        [
            shaping[0], shaping[1], step, slot[0], slot[1], w[0], w[1], folded[0], folded[1],
            folded[2], idle[0], idle[1], settled[0], settled[1],
        ]
    }
}

#[test]
fn every_rules_hooks_match_the_cpu() {
    let models = rule_models();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut input = Vec::new();
    for i in 0..CASES {
        input.push((i % models.len()) as u32);
        let mut real = |lo: f32, hi: f32| rng.random_range(lo..hi).to_bits();
        input.extend([
            real(-2.0, 2.0),
            [1f32, -1.0, 2.0, 0.0][i % 4].to_bits(),
            real(-3.0, 3.0),
            real(-1.0, 1.0),
            real(-1.0, 1.0),
            real(-5.0, 5.0),
            real(-5.0, 5.0),
            real(0.01, 1.0),
            if i % 2 == 0 { 1f32.to_bits() } else { 0 },
            real(-2.0, 2.0),
            real(-2.0, 2.0),
            real(-3.0, 3.0),
            real(-3.0, 3.0),
            real(-4.0, 4.0),
            real(0.0, 1.0),
        ]);
    }
    let Some(out) = probe("probe_rule", &models, &input, CASES, 14) else {
        return;
    };
    for (i, (c, o)) in input.chunks(16).zip(out.output.chunks(14)).enumerate() {
        let model = &models[c[0] as usize];
        let cpu = model.agent.rule.visit(RuleTwin { model, c: &c[1..] });
        for (k, (&gpu, cpu)) in o.iter().zip(cpu).enumerate() {
            let what = format!("{} output {k}", model.agent.rule.name());
            close(&what, i, f(gpu), cpu, 1e-6);
        }
    }
}

/// A rule's `act` and `after` on the CPU.
struct AfterTwin<'a> {
    model: &'a Model,
    own: &'a mut [f32],
    t: u32,
    h: f32,
    applied: f32,
    s_next: [f32; 2],
}

impl Visit for AfterTwin<'_> {
    type Out = ();

    fn visit<R: Rule>(self, rule: &R) {
        rule.act(&mut self.own[..R::HEAD], self.t, self.applied);
        let mut room = vec![0u32; self.model.layout.active];
        rule.after(self.model, self.own, self.t, self.h, self.s_next, &mut room);
    }
}

#[test]
fn every_rules_after_matches_the_cpu() {
    let models = rule_models();
    let n = models[0].layout.features;
    let stride = models
        .iter()
        .map(|m| m.agent.rule.own_len(n))
        .max()
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let cases = 256;
    let (mut input, mut own, mut cpu) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..cases {
        let trial = i % models.len();
        let m = &models[trial];
        // Steps before, inside and past a window's reach, feedback ±1, ±2 or none.
        let t = [0u32, 2, 7, 20, 63, 64, 500][i % 7] + rng.random_range(0..3);
        let h = [1f32, -1.0, 2.0, -2.0, 0.0][i % 5];
        let applied = rng.random_range(-1f32..1.0);
        let s_next = [rng.random(), rng.random()];
        // A state as a run leaves it: s in [0, 1], â in [−1, 1], small weights.
        let mut state: Vec<f32> = (0..m.agent.rule.own_len(n))
            .map(|_| rng.random_range(-0.5f32..1.0))
            .collect();
        input.extend([trial as u32, t, h.to_bits(), applied.to_bits()]);
        input.extend(s_next.map(f32::to_bits));
        own.extend(
            state
                .iter()
                .copied()
                .chain(std::iter::repeat_n(0.0, stride - state.len())),
        );
        m.agent.rule.visit(AfterTwin {
            model: m,
            own: &mut state,
            t,
            h,
            applied,
            s_next,
        });
        cpu.push(state);
    }
    let Some(g) = common::gpu(None) else {
        return;
    };
    let probe = Probe::new(&g).unwrap();
    let out = probe
        .run_with_own(
            "probe_after",
            &models,
            &input,
            Cases::PerWorkgroup(cases),
            0,
            (&own, stride),
        )
        .unwrap();
    for (i, (o, c)) in out.own.chunks(stride).zip(&cpu).enumerate() {
        for (&g, &c) in o.iter().zip(c) {
            // Up to 64 steps of fused multiply-adds.
            close("own state", i, g, c, 1e-5);
        }
    }
}
