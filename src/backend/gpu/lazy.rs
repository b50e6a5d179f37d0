//! The lazy kernel's batches (shaders/lazy.wgsl): records, ring and powers.

use super::buffers::{one_layout, own_states, past_states, LazyParts, Parts};
use super::layout::TrialState;
use super::{Batch, Config, Gpu, Group, Kernel, TrialParams};
use crate::backend::lazy::{
    current_weights, powers, ring_entries, ring_len, ring_sums, Lazy, Record,
};
use crate::model::feedback::{Memory, HISTORY};
use crate::model::record::BIN_FIELDS;
use crate::model::tiles::Layout;
use crate::model::Model;
use crate::model::Start;
use anyhow::bail;
use std::collections::HashMap;

impl Gpu {
    /// Bytes one trial of `layout` occupies across a lazy batch's buffers,
    /// its rule's own state taking `own` floats and its past angles `past`.
    pub fn lazy_bytes_per_trial(
        layout: &Layout,
        bins: u32,
        follow: u32,
        [own, past, path]: [usize; 3],
    ) -> u64 {
        let records = std::mem::size_of::<Record>() as u64 * layout.features as u64;
        let active = 4 * layout.active as u64;
        // The powers at most, when no two trials share their decays.
        let ring = 16 * ring_entries(ring_len(follow)) as u64 + 16 * (u64::from(follow) + 1);
        let fixed = (std::mem::size_of::<TrialParams>() + std::mem::size_of::<TrialState>()) as u64
            + 4 * (own.max(1) + past + path) as u64;
        records + active + ring + fixed + BIN_FIELDS as u64 * 4 * u64::from(bins)
    }

    /// The most trials one lazy batch of `group` may hold: every buffer within the
    /// adapter's binding and buffer limits, all within the memory budget.
    pub(super) fn max_lazy_batch(&self, group: &Group, bins: u32) -> usize {
        let largest = (std::mem::size_of::<Record>() as u64 * group.layout.features as u64)
            .max(4 * group.own as u64)
            .max(BIN_FIELDS as u64 * 4 * u64::from(bins))
            .max(4 * group.path as u64);
        self.fit(largest, group.bytes_per_trial(bins))
    }

    /// Uploads trials at their start for the lazy kernel, following each
    /// feature for `follow` steps (K, see `Gpu::follow`).
    pub fn upload_lazy(
        &self,
        models: &[Model],
        steps: u32,
        bin_steps: u32,
        follow: u32,
    ) -> anyhow::Result<Batch> {
        let layout = one_layout(models)?;
        let slots = ring_len(follow);
        let starts: Vec<Start> = models.iter().map(Start::new).collect();
        let scalars: Vec<TrialState> = starts
            .iter()
            .map(|s| TrialState::new(s.theta, 0.0, &Memory::new(s.theta), s.smoothed, 0))
            .collect();
        let active: Vec<u32> = starts
            .iter()
            .flat_map(|s| s.active.iter().copied())
            .collect();
        // Slot 0 holds s_0 with empty sums; records start zeroed (no live trace).
        let entries = ring_entries(slots);
        let mut ring = vec![[0.0f32; 4]; entries * models.len()];
        for (k, s) in starts.iter().enumerate() {
            let [s0, s1] = s.s;
            ring[k * entries + slots as usize] = [s0, s1, 0.0, 0.0];
        }
        let own: Vec<Vec<f32>> = models
            .iter()
            .zip(&starts)
            .map(|(m, s)| m.agent.rule.start(layout.features, s.s))
            .collect();
        let own = own_states(own.iter().map(Vec::as_slice));
        let past = past_states(models, starts.iter().map(|s| [s.theta; HISTORY]));
        let records = self.zeroed(
            "records",
            std::mem::size_of::<Record>() as u64 * layout.features as u64 * models.len() as u64,
        );
        let config = Config::for_batch(layout, models.len(), steps, bin_steps);
        let parts = Parts::new(&scalars, &active, &own, &past, records);
        Ok(self.lazy_batch(models, config, follow, parts, &ring))
    }

    /// Uploads the fast CPU backend's states, all after `t` steps, for the
    /// lazy kernel (the one-step check): the same records, ring and own states.
    pub fn upload_lazy_states(
        &self,
        models: &[Model],
        states: &[Lazy],
        t: u32,
        steps: u32,
        bin_steps: u32,
    ) -> anyhow::Result<Batch> {
        let layout = one_layout(models)?;
        let follow = states[0].follow();
        if states.iter().any(|s| s.follow() != follow) {
            bail!("the trials of a lazy batch must follow their features for the same K");
        }
        let entries = ring_entries(ring_len(follow));
        let scalars: Vec<TrialState> = states
            .iter()
            .map(|s| TrialState::new(s.theta, s.human, &s.trainer, s.smoothed, t))
            .collect();
        let active: Vec<u32> = states
            .iter()
            .flat_map(|s| s.active().iter().copied())
            .collect();
        let ring: Vec<[f32; 4]> = states.iter().flat_map(Lazy::ring).collect();
        let own = own_states(states.iter().map(|s| &s.own[..]));
        let past = past_states(models, states.iter().map(|s| s.trainer.past));
        debug_assert_eq!(ring.len(), entries * states.len());
        let records: Vec<Record> = states
            .iter()
            .flat_map(|s| s.records().iter().copied())
            .collect();
        let records = self.storage("records", bytemuck::cast_slice(&records));
        let mut config = Config::for_batch(layout, models.len(), steps, bin_steps);
        config.t_begin = t;
        config.t_end = t;
        let parts = Parts::new(&scalars, &active, &own, &past, records);
        Ok(self.lazy_batch(models, config, follow, parts, &ring))
    }

    /// The active features of s_t of a lazy batch, trial by trial, as the
    /// kernel's tile coder gave them.
    pub fn read_active(&self, batch: &Batch) -> anyhow::Result<Vec<u32>> {
        let mut active: Vec<u32> = self.read(&batch.active)?;
        active.truncate(batch.config.trials as usize * batch.config.active_count as usize);
        Ok(active)
    }

    /// Reads the batch's records back, trial after trial.
    pub fn read_records(&self, batch: &Batch) -> anyhow::Result<Vec<Record>> {
        self.read(&batch.vecs)
    }

    /// A lazy batch from its parts, with the ring and the powers of the
    /// trials' decays for K = `follow`.
    fn lazy_batch(
        &self,
        models: &[Model],
        mut config: Config,
        follow: u32,
        parts: Parts,
        ring: &[[f32; 4]],
    ) -> Batch {
        config.follow = follow;
        config.slots = ring_len(follow);
        let (pows, tables) = power_tables(models, follow);
        let parts = Parts {
            lazy: Some(LazyParts {
                ring: self.storage("ring", bytemuck::cast_slice(ring)),
                powers: self.storage("powers", bytemuck::cast_slice(&pows)),
                tables,
            }),
            ..parts
        };
        self.assemble(Kernel::Lazy, models, config, parts)
    }

    /// Each trial's current (w_μ, w_σ, v), vector after vector, as the dense
    /// reference holds them: the records with the ring's sums and the
    /// rule's slots folded in.
    pub fn read_lazy_weights(&self, batch: &Batch, models: &[Model]) -> anyhow::Result<Vec<f32>> {
        let records: Vec<Record> = self.read(&batch.vecs)?;
        let ring: Vec<[f32; 4]> = self.read(batch.ring.as_ref().expect("a lazy batch"))?;
        let n = batch.config.features as usize;
        let own = self.read_own(batch, |k| models[k].agent.rule.own_len(n))?;
        let slots = batch.config.slots as usize;
        let mut out = Vec::with_capacity(3 * n * models.len());
        for (k, model) in models.iter().enumerate() {
            let mut w = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            let own_ring = &ring[k * ring_entries(slots as u32)..][..slots];
            let trial = &records[k * n..(k + 1) * n];
            let current = current_weights(&model.agent, trial, &own[k], |since| {
                ring_sums(own_ring, since)
            });
            for (i, weights) in current.enumerate() {
                for (v, x) in w.iter_mut().zip(weights) {
                    v[i] = x;
                }
            }
            out.extend(w.into_iter().flatten());
        }
        Ok(out)
    }
}

/// The powers (c^j, λ_w^j, λ_r^j, 0), j in 0..=K, of each distinct set of
/// decays of `models` (c, λ_w and λ_r its rule's), table after table, and
/// each trial's first entry: a sweep's trials mostly share one, so the
/// kernel's reads of them stay in the cache.
fn power_tables(models: &[Model], follow: u32) -> (Vec<[f32; 4]>, Vec<u32>) {
    let mut pows: Vec<[f32; 4]> = Vec::new();
    let mut seen: HashMap<[u32; 3], u32> = HashMap::new();
    let tables = models
        .iter()
        .map(|m| {
            let a = &m.agent;
            let decays = [a.critic_decay, a.lambda_w, a.rule.decay()];
            *seen.entry(decays.map(f32::to_bits)).or_insert_with(|| {
                let first = pows.len() as u32;
                let [c, l, z] = decays.map(|d| powers(d, follow));
                pows.extend((0..c.len()).map(|j| [c[j], l[j], z[j], 0.0]));
                first
            })
        })
        .collect();
    (pows, tables)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::Params;

    #[test]
    fn trials_with_the_same_decays_share_one_table_of_powers() {
        let model = |lambda_w: f32, seed: u64| {
            Model::new(
                &Params {
                    lambda_w,
                    ..Params::default()
                },
                seed,
            )
        };
        let models = [model(0.3, 1), model(0.5, 2), model(0.3, 3)];
        let k = 4;
        let (pows, tables) = power_tables(&models, k);
        let len = k + 1;
        assert_eq!(tables, [0, len, 0]);
        assert_eq!(pows.len(), 2 * len as usize);
        // Each table is the trial's own (c^j, λ_w^j, λ_r^j, 0).
        for (m, &first) in models.iter().zip(&tables) {
            let a = &m.agent;
            let l = powers(a.lambda_w, k);
            let c = powers(a.critic_decay, k);
            for j in 0..len as usize {
                let row = pows[first as usize + j];
                assert_eq!((row[0], row[1], row[3]), (c[j], l[j], 0.0));
            }
        }
    }
}
