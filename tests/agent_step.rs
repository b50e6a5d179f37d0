//! One step of the reference agent against numbers computed by hand from
//! MODEL.md §4, on a layout small enough to follow: one 1×1 grid (4 tiles)
//! and the bias, so m = 2 active features out of 5.

use hfsweep::backend::dense::{dot, State};
use hfsweep::model::params::{self, Params, Value};
use hfsweep::model::rng::{draw, normal_pair, Purpose};
use hfsweep::model::Model;

fn params() -> Params {
    let mut values = params::defaults();
    let mut set = |key: &str, v: Value| values[params::spec(key).unwrap().0] = v;
    set("tile_resolutions", Value::IntList(vec![1]));
    set("tilings", Value::Int(1));
    set("p_feedback", Value::Real(1.0));
    set("p_correct", Value::Real(1.0));
    set("smear", Value::Real(0.5));
    Params::from_values(&values)
}

fn ones(active: &[u32], n: usize) -> Vec<f32> {
    let mut x = vec![0.0; n];
    for &i in active {
        x[i as usize] = 1.0;
    }
    x
}

#[test]
fn first_two_steps_match_algorithm_1() {
    let p = params();
    let model = Model::new(&p, 0x1234_5678_9abc);
    assert_eq!((model.layout.features, model.layout.active), (5, 2));
    let mut state = State::new(&model);
    let x0 = ones(&state.active, 5);
    let theta0 = model.task.center;

    // Step 0 from zero weights: μ = 0, σ = max(0.01, e⁰) = 1, a = z.
    let w = draw(model.key, 0, Purpose::Policy, 0);
    let a0 = normal_pair(w[0], w[1]).0;
    let r0 = state.step(&model, 0).expect("finite");
    assert_eq!(r0.sigma, 1.0);
    let theta1 = (theta0 + a0.clamp(-0.1, 0.1)).clamp(0.0349, 1.5446);
    assert_eq!(state.theta, theta1);
    let target1 = model.task.target(1);
    let e1 = (theta1 - target1).abs();
    assert_eq!(r0.tracking_error, e1);
    let mdp1 = if e1 < 0.1 {
        1.0
    } else {
        -e1 / (1.5446 - 0.0349)
    };
    assert_eq!(r0.mdp_reward, mdp1);
    // P(feedback) = P(correct) = 1: h is +1 iff the step moved toward θ*(1); H_1 = h.
    let h1 = if (theta1 - target1).abs() < (theta0 - target1).abs() {
        1.0
    } else {
        -1.0
    };
    assert_eq!(r0.human_reward, h1);
    assert_eq!(r0.feedback_count, 1.0);
    // δ = r + γ·0 − 0, with α_v = 0.1/2, α_μ = α_σ = 0.01/2.
    let d0 = mdp1 + h1;
    for i in 0..5 {
        assert_eq!(state.e_v[i], x0[i]);
        assert_eq!(state.v[i], 0.05 * d0 * x0[i]);
        assert_eq!(state.e_mu[i], a0 * x0[i]);
        assert_eq!(state.w_mu[i], 0.005 * d0 * (a0 * x0[i]));
        assert_eq!(state.e_sigma[i], (a0 * a0 - 1.0) * x0[i]);
        assert_eq!(state.w_sigma[i], 0.005 * d0 * ((a0 * a0 - 1.0) * x0[i]));
    }

    // Step 1: the traces decay (λ_v·γ = 0.63 for the critic, λ_w = 0.3 for the actor).
    let x1 = ones(&state.active, 5);
    let before = state.clone();
    let mu1 = dot(&before.w_mu, &before.active);
    let sigma1 = dot(&before.w_sigma, &before.active).exp().max(0.01);
    let w = draw(model.key, 1, Purpose::Policy, 0);
    let a1 = mu1 + sigma1 * normal_pair(w[0], w[1]).0;
    let r1 = state.step(&model, 1).expect("finite");
    assert_eq!(r1.sigma, sigma1);
    let target2 = model.task.target(2);
    let theta2 = (theta1 + a1.clamp(-0.1, 0.1)).clamp(0.0349, 1.5446);
    let h2 = if (theta2 - target2).abs() < (theta1 - target2).abs() {
        1.0
    } else {
        -1.0
    };
    assert_eq!(r1.human_reward, 0.5 * h1 + h2);
    let x2 = ones(&state.active, 5);
    let v_next: f32 = (0..5)
        .map(|i| before.v[i] * x2[i])
        .filter(|&t| t != 0.0)
        .sum();
    let v_now: f32 = (0..5)
        .map(|i| before.v[i] * x1[i])
        .filter(|&t| t != 0.0)
        .sum();
    let d1 = (r1.mdp_reward + r1.human_reward) + 0.9 * v_next - v_now;
    for i in 0..5 {
        let ev = (0.63f32 * before.e_v[i] + x1[i]).min(1.0);
        assert!((state.e_v[i] - ev).abs() < 1e-6, "e_v[{i}]");
        assert!(
            (state.v[i] - (before.v[i] + 0.05 * d1 * ev)).abs() < 1e-6,
            "v[{i}]"
        );
        let emu = 0.3 * before.e_mu[i] + (a1 - mu1) * x1[i];
        assert!((state.e_mu[i] - emu).abs() < 1e-6, "e_mu[{i}]");
        assert!(
            (state.w_mu[i] - (before.w_mu[i] + 0.005 * d1 * emu)).abs() < 1e-6,
            "w_mu[{i}]"
        );
        let es = 0.3 * before.e_sigma[i] + ((a1 - mu1).powi(2) - sigma1 * sigma1) * x1[i];
        assert!((state.e_sigma[i] - es).abs() < 1e-5, "e_sigma[{i}]");
        assert!(
            (state.w_sigma[i] - (before.w_sigma[i] + 0.005 * d1 * es)).abs() < 1e-6,
            "w_sigma[{i}]"
        );
    }
}

#[test]
fn a_diverging_policy_stops_the_trial() {
    let p = params();
    let model = Model::new(&p, 1);
    let mut state = State::new(&model);
    let i = state.active[0] as usize;
    state.w_sigma[i] = f32::INFINITY;
    assert!(state.step(&model, 0).is_none());
}
