//! How a batch's steps reach the device: dispatches whose length is measured
//! to take about `DISPATCH`, several to a submission, and two submissions in
//! flight, so that the device does not wait while the host checks the last.
//! Each dispatch checks in the kernel that every running trial starts where
//! the last one left it; per submission the host reads back its 8-byte
//! record, and the passes' timestamps where the adapter has them.

use super::{Batch, Config, Gpu, Kernel};
use crate::model::Model;
use anyhow::Context as _;
use std::collections::VecDeque;
use std::sync::mpsc;
use std::time::Instant;

/// Device time one dispatch aims at, seconds: far below the watchdogs that
/// operating systems put on GPU work (about 2 s), long enough that a
/// dispatch's launch is a small share of it.
const DISPATCH: f64 = 0.02;
/// Device time one submission aims at: long enough that its check's round
/// trip is a small share, short enough for a progress bar that moves.
const SUBMISSION: f64 = 0.06;
/// The most dispatches in one submission (and one more that checks the last).
pub(super) const MOST_PER_SUBMISSION: u32 = 64;
/// Steps of a batch's first dispatch, before any is measured, and at most
/// of every dispatch on a software adapter. Measured on lavapipe (Mesa
/// 22.3), with a lazy kernel that gave each trial a workgroup: 100 lazy
/// steps per dispatch ran only 3 % faster than 20, but 1 step per dispatch
/// 30 % slower (a dispatch costs it about 5 ms). A software adapter has no
/// watchdog to keep dispatches short for.
const FIRST_STEPS: u32 = 20;
/// Loop iterations one invocation may run in a dispatch on a software
/// adapter: lavapipe's compiler (gallivm) ends every loop of a shader
/// invocation, eight lanes run together, once they have run 65 535
/// iterations in all, without an error (dispatches of more than about 80
/// dense or 150 lazy steps of the kernels that gave each trial a workgroup
/// ended early so). Most of it: `loops_per_step` prices a step's worst case.
const SOFTWARE_LOOPS: f64 = 0.8 * 65_535.0;
/// The most steps of one dispatch on a hardware adapter.
const MOST_STEPS: u32 = 4096;
/// Submissions in flight: one running while the host checks the other.
pub(super) const IN_FLIGHT: usize = 2;

/// A batch's steps per dispatch and dispatches per submission, measured
/// again at every submission as the batch runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Pace {
    pub steps: u32,
    pub per_submission: u32,
    /// The fewest and most steps one dispatch may take on this adapter.
    least: u32,
    most: u32,
}

impl Pace {
    /// Before any measurement, for a batch of `models` on a software adapter
    /// or not: `FIRST_STEPS`, fewer where a rule makes a step dearer, one
    /// dispatch a submission; on a software adapter also within
    /// `SOFTWARE_LOOPS` at `loops` loop iterations a step (`loops_per_step`).
    pub fn new(models: &[Model], software: bool, loops: f64) -> Pace {
        let first = first_steps(models);
        let (least, most) = if software {
            let first = ((SOFTWARE_LOOPS / loops) as u32).clamp(1, first);
            (first, first)
        } else {
            (1, MOST_STEPS)
        };
        Pace {
            steps: first,
            per_submission: 1,
            least,
            most,
        }
    }

    /// After a submission of `steps` steps in all took `seconds` of device
    /// time: dispatches of about `DISPATCH`, submissions of about `SUBMISSION`.
    pub fn measured(&mut self, steps: u32, seconds: f64) {
        if steps == 0 || seconds.is_nan() || seconds <= 0.0 {
            return;
        }
        let per_step = seconds / f64::from(steps);
        // Float-to-integer casts saturate: a very fast step gives `most`.
        self.steps = ((DISPATCH / per_step).round() as u32).clamp(self.least, self.most);
        let dispatch = per_step * f64::from(self.steps);
        self.per_submission =
            ((SUBMISSION / dispatch).round() as u32).clamp(1, MOST_PER_SUBMISSION);
    }
}

/// The loop iterations of one step at its dearest, as one invocation of
/// `kernel` runs them on eight lanes at once (every pass through a loop
/// counts, the last one too): the four passes over the m active features
/// and their five walks of the tiles (the settle's two), each walk's inner
/// loop checked once a feature and looping once more every T/3 features;
/// the ring's K slots, the EMG's samples and the draws' Philox rounds (and
/// the dense kernel's pass over its share of every feature); and, where a
/// trial may get feedback, a rule's credit to n steps, two walking passes
/// each, as if one of the eight lanes credited at every step.
pub(super) fn loops_per_step(kernel: Kernel, config: &Config, models: &[Model], lanes: u32) -> f64 {
    let m = f64::from(config.active_count);
    let samples = models
        .iter()
        .map(|x| x.emg.samples_per_step)
        .max()
        .unwrap_or(1);
    let walk = 1.0 + 3.0 / f64::from(config.tilings.max(1));
    let mut step =
        (4.0 + 5.0 * walk) * m + 2.0 * f64::from(config.follow) + 12.0 * f64::from(samples) + 150.0;
    if kernel == Kernel::Dense {
        step += 2.0 * f64::from(config.features) / f64::from(lanes);
    }
    let credit = models
        .iter()
        .filter(|x| x.trainer.p_feedback > 0.0)
        .map(|x| f64::from(x.agent.rule.credited_steps()) * 2.0 * (1.0 + walk) * m)
        .fold(0.0, f64::max);
    step + credit
}

/// `FIRST_STEPS` for a batch of `models`, fewer where a rule makes a step
/// dearer (`Rule::cost`), so that a dispatch's work stays about the same.
fn first_steps(models: &[Model]) -> u32 {
    let dearest = models
        .iter()
        .map(|m| m.agent.rule.cost(m.trainer.p_feedback))
        .fold(1.0f32, f32::max);
    ((FIRST_STEPS as f32 / dearest) as u32).max(1)
}

/// The timestamp queries of a batch's passes, one set per submission in
/// flight, and the adapter's nanoseconds per tick.
pub(super) struct Timing {
    sets: Vec<wgpu::QuerySet>,
    resolved: Vec<wgpu::Buffer>,
    period: f64,
}

/// Queries one submission writes: a begin and an end per dispatch.
const QUERIES: u32 = 2 * (MOST_PER_SUBMISSION + 1);

impl Timing {
    pub fn new(device: &wgpu::Device, queue: &wgpu::Queue) -> Timing {
        let sets = (0..IN_FLIGHT)
            .map(|_| {
                device.create_query_set(&wgpu::QuerySetDescriptor {
                    label: Some("pass timestamps"),
                    ty: wgpu::QueryType::Timestamp,
                    count: QUERIES,
                })
            })
            .collect();
        let resolved = (0..IN_FLIGHT)
            .map(|_| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("resolved timestamps"),
                    size: u64::from(QUERIES) * u64::from(wgpu::QUERY_SIZE),
                    usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                })
            })
            .collect();
        Timing {
            sets,
            resolved,
            period: f64::from(queue.get_timestamp_period()),
        }
    }
}

/// A submission in flight: what it ran, and where its record comes back.
struct Flight {
    index: wgpu::SubmissionIndex,
    staging: wgpu::Buffer,
    mapped: mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
    /// Workgroups dispatched by its end.
    dispatched: u32,
    t_begin: u32,
    t_end: u32,
    passes: u32,
    /// When its encoding began.
    submitted: Instant,
    /// Whether it ends with the empty dispatch that checks the last.
    last: bool,
}

impl Gpu {
    /// Advances every trial of the batch to step `t_end`; `progress` gets
    /// the trial-steps done. Two submissions are kept in flight, each of
    /// `Pace` dispatches; each dispatch checks that every running trial
    /// starts where the last one left it, a last, empty dispatch checks the
    /// final one, and a cut-short dispatch fails the run.
    pub fn advance(
        &self,
        batch: &mut Batch,
        t_end: u32,
        progress: &dyn Fn(u64),
    ) -> anyhow::Result<()> {
        let began = Instant::now();
        let mut flights: VecDeque<Flight> = VecDeque::new();
        let (mut slot, mut queued_last) = (0, false);
        let mut last_done = began;
        let (mut submitted, mut waited) = (0.0, 0.0);
        // The passes' time by timestamps, once any read more than zero.
        let mut device: Option<f64> = None;
        loop {
            while flights.len() < IN_FLIGHT && !queued_last {
                let flight = self.submit(batch, t_end, slot);
                submitted += flight.submitted.elapsed().as_secs_f64();
                queued_last = flight.last;
                flights.push_back(flight);
                slot = (slot + 1) % IN_FLIGHT;
            }
            let Some(flight) = flights.pop_front() else {
                break;
            };
            let wait = Instant::now();
            let words = self.landed(&flight)?;
            let now = Instant::now();
            waited += (now - wait).as_secs_f64();
            progress(u64::from(flight.t_end - flight.t_begin) * u64::from(batch.config.trials));
            // Its device time: by its timestamps, else from when the device
            // could start it (submitted, and the one before done) to its end.
            // (An adapter whose timestamps read zero gives none.)
            let stamped = batch
                .timing
                .as_ref()
                .map(|t| pass_seconds(&words[2..], flight.passes, t.period))
                .filter(|&s| s > 0.0);
            let took = stamped.unwrap_or((now - flight.submitted.max(last_done)).as_secs_f64());
            if let Some(s) = stamped {
                *device.get_or_insert(0.0) += s;
            }
            last_done = now;
            batch.pace.measured(flight.t_end - flight.t_begin, took);
        }
        let busy = began.elapsed().as_secs_f64();
        self.add_phases(|p| {
            p.submit += submitted;
            p.wait += waited;
            p.busy += busy;
            if let Some(d) = device {
                *p.device.get_or_insert(0.0) += d;
            }
        });
        Ok(())
    }

    /// Waits for a submission and reads its record: the words of the
    /// dispatch counter, then its timestamps. Fails if the device faulted or
    /// cut a dispatch short.
    fn landed(&self, flight: &Flight) -> anyhow::Result<Vec<u32>> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(flight.index.clone()),
                timeout: None,
            })
            .context("waiting for the GPU")?;
        flight
            .mapped
            .recv()
            .context("the GPU dropped a readback")?
            .context("mapping a dispatch record")?;
        let words: Vec<u32> = bytemuck::cast_slice(
            &flight
                .staging
                .get_mapped_range(..)
                .context("reading a dispatch record")?,
        )
        .to_vec();
        self.check_fault()?;
        let (behind, done) = (words[0], words[1]);
        if behind > 0 || done != flight.dispatched {
            return Err(crate::backend::Failed {
                what: format!(
                    "the GPU ended a dispatch early ({behind} trials behind by step {}; {done} of {} workgroups done): the adapter cut the work short",
                    flight.t_end, flight.dispatched
                ),
                advice: "the results written so far are whole: continue with --resume on another adapter, or with --backend cpu",
            }
            .into());
        }
        Ok(words)
    }

    /// An encoder holding `passes` compute passes over every binding window
    /// of the batch, each pass's config copied from `slot`'s buffer first.
    fn passes(&self, batch: &Batch, slot: usize, passes: u32) -> wgpu::CommandEncoder {
        let size = std::mem::size_of_val(&batch.config) as u64;
        let configs_buffer = &batch.configs[slot];
        let mut encoder = self.device.create_command_encoder(&Default::default());
        for i in 0..passes {
            encoder.copy_buffer_to_buffer(
                configs_buffer,
                u64::from(i) * size,
                &batch.config_buffer,
                0,
                size,
            );
            let timestamp_writes =
                batch
                    .timing
                    .as_ref()
                    .map(|t| wgpu::ComputePassTimestampWrites {
                        query_set: &t.sets[slot],
                        beginning_of_pass_write_index: Some(2 * i),
                        end_of_pass_write_index: Some(2 * i + 1),
                    });
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: None,
                timestamp_writes,
            });
            pass.set_pipeline(self.pipeline_of(batch.kernel));
            for (workgroups, group) in &batch.windows {
                pass.set_bind_group(0, group, &[]);
                pass.dispatch_workgroups(*workgroups, 1, 1);
            }
        }
        encoder
    }

    /// Queues one submission: up to `per_submission` dispatches of the
    /// batch's pace from `config.t_end` toward `t_end`, and, once they reach
    /// it, one dispatch of no steps that checks the last; then its record.
    fn submit(&self, batch: &mut Batch, t_end: u32, slot: usize) -> Flight {
        let began = Instant::now();
        let t_begin = batch.config.t_end;
        let mut configs = Vec::new();
        while configs.len() < batch.pace.per_submission as usize && batch.config.t_end < t_end {
            batch.config.t_begin = batch.config.t_end;
            batch.config.t_end = (batch.config.t_begin + batch.pace.steps).min(t_end);
            configs.push(batch.config);
        }
        let last = batch.config.t_end >= t_end;
        if last {
            batch.config.t_begin = batch.config.t_end;
            configs.push(batch.config);
        }
        // Counted modulo 2^32, as the kernel's atomic counter wraps.
        let groups: u32 = batch.windows.iter().map(|(workgroups, _)| workgroups).sum();
        batch.dispatched = batch
            .dispatched
            .wrapping_add(groups.wrapping_mul(configs.len() as u32));
        // Ordered: the write lands before this submission runs, and after
        // the last one that read this slot (it has been waited for).
        let configs_buffer = &batch.configs[slot];
        self.queue
            .write_buffer(configs_buffer, 0, bytemuck::cast_slice(&configs));
        let passes = configs.len() as u32;
        let stamps = u64::from(2 * passes) * u64::from(wgpu::QUERY_SIZE);
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dispatch record"),
            size: 8 + if batch.timing.is_some() { stamps } else { 0 },
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut encoder = self.passes(batch, slot, passes);
        encoder.copy_buffer_to_buffer(&batch.progress, 0, &staging, 0, 8);
        if let Some(t) = &batch.timing {
            encoder.resolve_query_set(&t.sets[slot], 0..2 * passes, &t.resolved[slot], 0);
            encoder.copy_buffer_to_buffer(&t.resolved[slot], 0, &staging, 8, stamps);
        }
        let index = self.queue.submit([encoder.finish()]);
        let (tx, mapped) = mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, .., move |r| {
            let _ = tx.send(r);
        });
        Flight {
            index,
            staging,
            mapped,
            dispatched: batch.dispatched,
            t_begin,
            t_end: batch.config.t_end,
            passes,
            submitted: began,
            last,
        }
    }
}

/// Seconds the `passes` passes took by their (begin, end) timestamps, as
/// 64-bit ticks in pairs of 32-bit words, `period` nanoseconds a tick.
fn pass_seconds(words: &[u32], passes: u32, period: f64) -> f64 {
    let tick = |i: usize| u64::from(words[2 * i]) | u64::from(words[2 * i + 1]) << 32;
    (0..passes as usize)
        .map(|p| tick(2 * p + 1).saturating_sub(tick(2 * p)) as f64)
        .sum::<f64>()
        * period
        * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pace_aims_at_the_dispatch_and_submission_targets() {
        let mut pace = Pace {
            steps: 20,
            per_submission: 1,
            least: 1,
            most: MOST_STEPS,
        };
        // 1 ms a step: 20 steps a dispatch, three a submission.
        pace.measured(20, 0.02);
        assert_eq!((pace.steps, pace.per_submission), (20, 3));
        // A fast device: long dispatches, up to the most allowed.
        pace.measured(20, 2e-6);
        assert_eq!(
            (pace.steps, pace.per_submission),
            (MOST_STEPS, MOST_PER_SUBMISSION)
        );
        // A slow one: a step a dispatch, one dispatch a submission.
        pace.measured(2, 1.0);
        assert_eq!((pace.steps, pace.per_submission), (1, 1));
        // Nothing measured changes nothing.
        pace.measured(0, 1.0);
        pace.measured(5, 0.0);
        assert_eq!((pace.steps, pace.per_submission), (1, 1));
        // A software adapter's dispatches keep their first length.
        let mut fixed = Pace {
            steps: 20,
            per_submission: 1,
            least: 20,
            most: 20,
        };
        fixed.measured(20, 2e-6);
        assert_eq!(
            (fixed.steps, fixed.per_submission),
            (20, MOST_PER_SUBMISSION)
        );
        fixed.measured(2, 1.0);
        assert_eq!((fixed.steps, fixed.per_submission), (20, 1));
    }

    #[test]
    fn pass_time_is_the_sum_of_each_pass_end_less_its_begin() {
        // Two passes: 100 → 400 ticks, and 2^32 → 2^32 + 100; 2 ns a tick.
        let words = [100, 0, 400, 0, 0, 1, 100, 1];
        assert!((pass_seconds(&words, 2, 2.0) - 800e-9).abs() < 1e-15);
    }
}
