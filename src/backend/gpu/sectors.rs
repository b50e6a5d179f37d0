//! The device's bandwidth for random 32-byte sectors (shaders/sectors.wgsl),
//! the lazy kernel's access pattern, which the cost model takes at
//! `cost::assumptions::SECTOR_EFFICIENCY` of the memory's rated bandwidth
//! (`bench --sectors`, scripts/gpu-check).

use super::Gpu;
use crate::twin::{twin_struct, Twin};
use anyhow::Context as _;
use std::time::Instant;

twin_struct! {
    /// One buffer's sweep: its sectors, the reads an invocation makes, and
    /// a salt of its own for the places.
    pub struct SectorSweep {
        pub sectors: u32,
        pub rounds: u32,
        pub salt: u32,
        pub pad: u32,
    }
}

/// The bench's module: its struct and bindings, then shaders/sectors.wgsl.
fn module() -> String {
    format!(
        "{}{}{}",
        SectorSweep::wgsl(),
        super::bindings::wgsl(super::bindings::SECTORS),
        include_str!("../../../shaders/sectors.wgsl")
    )
}

/// Sector reads an invocation makes in one dispatch.
const ROUNDS: u32 = 16;
/// Invocations a workgroup (shaders/sectors.wgsl).
const WORKGROUP: u64 = 64;

/// What a measurement moved, and in what time.
pub struct Sectors {
    /// The bytes the sectors were drawn from.
    pub span: u64,
    /// Bytes read and written.
    pub moved: u64,
    pub seconds: f64,
}

impl Sectors {
    pub fn bytes_per_second(&self) -> f64 {
        self.moved as f64 / self.seconds
    }
}

/// The workgroups of a dispatch over a buffer of `sectors` sectors that
/// reads each twice on average, as a grid within 65 535 a dimension.
fn grid(sectors: u64) -> (u32, u32) {
    let groups = (2 * sectors).div_ceil(u64::from(ROUNDS) * WORKGROUP).max(1);
    let x = groups.min(super::MAX_DISPATCH as u64);
    (x as u32, groups.div_ceil(x) as u32)
}

/// Sector reads a dispatch of `grid` makes.
fn reads((x, y): (u32, u32)) -> u64 {
    u64::from(x) * u64::from(y) * WORKGROUP * u64::from(ROUNDS)
}

impl Gpu {
    /// Random sectors of `span` bytes of device memory (in buffers of at
    /// most one binding each) read, a quarter written back, each sector
    /// about twice a pass, `passes` passes; the time from the first
    /// submission to the last one's end.
    pub fn sectors(&self, span: u64, passes: u32) -> anyhow::Result<Sectors> {
        let pipeline =
            super::shader::plain_pipeline(&self.device, &self.info, &module(), "sectors")?;
        let layout = pipeline.get_bind_group_layout(0);
        let each = (self.binding_limit() / 32 * 32).max(32);
        let (x, y) = grid(each / 32);
        let sums = self.zeroed("sector sums", 4 * u64::from(x) * u64::from(y) * WORKGROUP);
        let mut buffers = Vec::new();
        let mut left = span.max(32) / 32 * 32;
        while left > 0 {
            let size = left.min(each);
            left -= size;
            let data = self.zeroed("sectors", size);
            let salt = buffers.len() as u32 * 7919;
            let sweep = SectorSweep {
                sectors: (size / 32) as u32,
                rounds: ROUNDS,
                salt,
                pad: 0,
            };
            let uniform = self.uniform("sector sweep", bytemuck::bytes_of(&sweep));
            let group = self.bind_group(&layout, &[&uniform, &data, &sums]);
            buffers.push((group, grid(size / 32), data, uniform));
        }
        self.check_fault()?;
        let began = Instant::now();
        for _ in 0..passes {
            for (group, (x, y), ..) in &buffers {
                let mut encoder = self.device.create_command_encoder(&Default::default());
                {
                    let mut pass = encoder.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&pipeline);
                    pass.set_bind_group(0, group, &[]);
                    pass.dispatch_workgroups(*x, *y, 1);
                }
                self.queue.submit([encoder.finish()]);
            }
        }
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .context("waiting for the GPU")?;
        let seconds = began.elapsed().as_secs_f64();
        self.check_fault()?;
        // Each read is a sector; a quarter of them are written back.
        let per_pass: u64 = buffers.iter().map(|(_, g, ..)| reads(*g)).sum();
        let read = per_pass * u64::from(passes);
        Ok(Sectors {
            span,
            moved: 32 * (read + read / 4),
            seconds,
        })
    }
}
