//! What runs where and how fast: plan, check, bench, devices, params.

use super::args::{BenchArgs, CheckArgs, Checked, PlanArgs};
use super::{out, outln};
use hfsweep::backend::{self, Choice};
use hfsweep::check::Subject;
use hfsweep::say;
use hfsweep::sweep::Sweep;

pub fn plan(args: PlanArgs) -> anyhow::Result<()> {
    let PlanArgs {
        sweep,
        backend,
        how,
    } = args;
    let sweep = Sweep::load(&sweep)?;
    let options = how.into_options();
    let asked = !backend.is_empty();
    let choices = match asked {
        true => backend,
        false => defaults(&options, &[Choice::Cpu, Choice::CpuRef]),
    };
    let mut picked: Vec<Box<dyn backend::Backend>> = Vec::new();
    let mut missing = None;
    for choice in choices {
        match backend::select(choice, &options) {
            Ok((b, _)) if picked.iter().all(|p| p.name() != b.name()) => picked.push(b),
            Ok(_) => {}
            Err(e) if choice == Choice::Gpu => missing = Some(format!("{e:#}")),
            Err(e) => return Err(e),
        }
    }
    let mut backends: Vec<&dyn backend::Backend> = picked.iter().map(|b| b.as_ref()).collect();
    out!("{}", hfsweep::plan::describe(&sweep, &backends));
    match missing {
        Some(e) => outln!("  gpu: none ({e})"),
        None if !asked && !backends.iter().any(|b| b.name().starts_with("gpu")) => {
            outln!("  gpu: no hardware adapter found (--backend gpu plans on a software one)")
        }
        None => {}
    }
    // A tuned population that no backend here can hold is refused.
    let opts = hfsweep::run::RunOptions::default();
    let refusals: Vec<String> = backends
        .iter()
        .filter_map(|b| {
            let e = hfsweep::run::check_population_fits(&sweep, *b, &opts).err()?;
            Some(format!("{}: {e}", b.name()))
        })
        .collect();
    if refusals.len() == backends.len() {
        return Err(hfsweep::sweep::InputError::new(format!(
            "no backend here can hold the tuned population:\n  {}",
            refusals.join("\n  ")
        ))
        .into());
    }
    for line in &refusals {
        outln!("  cannot tune here: {line}");
    }
    // The dense reference is for checking, not for sweeps: not timed.
    backends.retain(|b| b.name() != "cpu-ref");
    out!("{}", hfsweep::plan::estimates(&sweep, &backends));
    Ok(())
}

pub fn check(args: CheckArgs) -> anyhow::Result<()> {
    let CheckArgs {
        sweep,
        backend,
        trials,
        steps,
        fused,
        how,
    } = args;
    let sweep = Sweep::load(&sweep)?;
    // The reference runs on the CPU whatever is checked against it.
    hfsweep::backend::isa::Isa::chosen().map_err(anyhow::Error::msg)?;
    let options = how.into_options();
    if fused && matches!(backend, Some(Checked::Gpu)) {
        return Err(hfsweep::sweep::InputError::new(
            "check --fused fuses the fast CPU backend's multiply-adds: use it with --backend cpu"
                .to_string(),
        )
        .into());
    }
    let backend = match backend {
        Some(b) => b,
        None if fused => Checked::Cpu,
        None if options.hardware_gpu() => Checked::Gpu,
        None => {
            say!("check: no hardware GPU adapter found, so the fast CPU backend is checked (--backend gpu checks a software adapter)");
            Checked::Cpu
        }
    };
    let device;
    let subject = match backend {
        Checked::Gpu => {
            device = options.open_gpu()?;
            Subject::Gpu(&device)
        }
        Checked::Cpu => Subject::Cpu {
            cutoff: options.cutoff,
            fused,
        },
    };
    let report = hfsweep::check::check(&subject, &sweep, trials, steps)?;
    out!("{}", report.text);
    if !report.passed {
        return Err(anyhow::anyhow!(
            "the backend and the CPU reference disagree beyond the tolerances above"
        ));
    }
    Ok(())
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let BenchArgs {
        backend,
        trials,
        steps,
        repeats,
        feedback_model,
        batch,
        serial,
        cost,
        sectors,
        how,
    } = args;
    let options = how.into_options();
    let models: Vec<&str> = feedback_model.iter().map(String::as_str).collect();
    if cost {
        out!("{}", hfsweep::bench::cost(steps, &models, options.cutoff));
        return Ok(());
    }
    if let Some(span) = sectors {
        return bandwidth(&options, span, repeats);
    }
    let asked = !backend.is_empty();
    let backend = match asked {
        true => backend,
        false => defaults(&options, &[Choice::Cpu]),
    };
    if !asked && !backend.contains(&Choice::Gpu) {
        say!("bench: no hardware GPU adapter found, so the CPU is measured (--backend gpu measures a software adapter)");
    }
    let mut picked = Vec::new();
    for choice in backend {
        match backend::select(choice, &options) {
            Ok((b, line)) => {
                say!("{line}");
                picked.push(b);
            }
            // A machine without a GPU still benchmarks its CPU.
            Err(e) if choice == Choice::Gpu => say!("skipping gpu: {e:#}"),
            Err(e) => return Err(e),
        }
    }
    let refs: Vec<&dyn backend::Backend> = picked.iter().map(|b| b.as_ref()).collect();
    let runs = hfsweep::bench::Runs {
        repeats,
        batch: batch.map(|b| b as usize),
        serial,
    };
    say!(
        "measuring {trials} trials × {steps} steps {repeats} times each (the reference on {} trials); rates in trial-steps per second",
        hfsweep::bench::reference_trials(trials as usize)
    );
    out!(
        "{}",
        hfsweep::bench::report(&refs, trials as usize, steps, &models, runs)?
    );
    Ok(())
}

/// `bench --sectors`: the GPU's bandwidth for random 32-byte sectors over
/// `span` bytes (at most its batch budget), each buffer swept `passes`
/// times, beside the cost model's assumption for the devices it models.
fn bandwidth(options: &backend::Options, span: u64, passes: u32) -> anyhow::Result<()> {
    let gpu = options.open_gpu()?;
    say!("backend: {}", backend::Backend::label(&gpu));
    let budget = backend::Backend::device_budget(&gpu).unwrap_or(span);
    if span > budget {
        say!("bench: {} is more than the batch budget of {}; measuring over that (--gpu-memory raises it)", hfsweep::memory::bytes(span), hfsweep::memory::bytes(budget));
    }
    let s = gpu.sectors(span.min(budget), passes.max(1))?;
    let assumed = hfsweep::cost::DEVICES
        .iter()
        .map(|d| {
            format!(
                "{} {:.2} TB/s",
                d.name,
                d.bandwidth * hfsweep::cost::assumptions::SECTOR_EFFICIENCY / 1e12
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    outln!(
        "random 32-byte sectors over {}, a quarter written back: {:.1} GB/s ({} moved in {:.3} s); the cost model assumes {} of the rated bandwidth: {assumed}",
        hfsweep::memory::bytes(s.span),
        s.bytes_per_second() / 1e9,
        hfsweep::memory::bytes(s.moved),
        s.seconds,
        hfsweep::cost::assumptions::SECTOR_EFFICIENCY
    );
    Ok(())
}

/// A command's backends where none is named: `cpu_side`, and the GPU
/// where `auto` would take it (`Options::hardware_gpu`).
fn defaults(options: &backend::Options, cpu_side: &[Choice]) -> Vec<Choice> {
    let mut choices = cpu_side.to_vec();
    if options.hardware_gpu() {
        choices.push(Choice::Gpu);
    }
    choices
}

pub fn devices() -> anyhow::Result<()> {
    outln!(
        "cpu: {} threads; instruction set: {}",
        rayon::current_num_threads(),
        hfsweep::backend::isa::Isa::describe()
    );
    let adapters = hfsweep::backend::gpu::adapters();
    // (A binding that cannot be read is said, not fatal: this is where the
    // messages send the user to look.)
    match hfsweep::backend::gpu::bound() {
        Ok(bound) => {
            for b in bound {
                outln!("{}={}: a scheduler's binding, which chooses the GPU (--adapter INDEX|UUID|NAME overrides it)", b.variable, b.value);
            }
        }
        Err(e) => outln!("{e}"),
    }
    if adapters.is_empty() {
        outln!("no GPU adapter found; runs use the CPU (on Linux, Mesa's lavapipe gives a software adapter: apt-get install mesa-vulkan-drivers)");
    }
    for (i, a) in adapters.into_iter().enumerate() {
        let bus = if a.pci_bus_id.is_empty() {
            "unknown"
        } else {
            &a.pci_bus_id
        };
        let uuid = a
            .uuid
            .as_ref()
            .map_or("unknown".into(), |u| format!("GPU-{u}"));
        outln!(
            "{i}: {} ({}, {}, {}, {})\n  PCI bus {bus}, UUID {uuid}\n  max_storage_buffer_binding_size {}, max_buffer_size {}, max_compute_workgroups_per_dimension {}",
            a.name,
            if a.hardware { "hardware" } else { "software" },
            a.kind,
            a.backend,
            a.driver,
            hfsweep::memory::bytes(a.max_storage_buffer_binding_size),
            hfsweep::memory::bytes(a.max_buffer_size),
            a.max_compute_workgroups_per_dimension
        );
    }
    Ok(())
}

pub fn params() -> anyhow::Result<()> {
    out!("{}", hfsweep::plan::parameters());
    Ok(())
}
