//! The instruction set the CPU backends' hot loops are compiled for, chosen
//! when the program runs: the widest this CPU has, or the one
//! `HFSWEEP_CPU_ISA` names. Each path is the same Rust compiled once more
//! with wider vectors enabled (`#[target_feature]`); Rust neither fuses nor
//! reorders floating-point operations, so every path gives the same bits
//! (docs/BACKENDS.md, "Instruction sets").

use std::sync::OnceLock;

/// The environment variable that forces a path, for tests and measurement.
pub const VARIABLE: &str = "HFSWEEP_CPU_ISA";

/// A path of the CPU backends' hot loops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The baseline build: SSE2 on x86-64, NEON on AArch64.
    Scalar,
    Avx2,
    /// AVX-512 F, BW, DQ and VL.
    Avx512,
    /// AArch64's baseline, which has NEON: the same build as `scalar` there.
    Neon,
}

const ALL: [Isa; 4] = [Isa::Scalar, Isa::Avx2, Isa::Avx512, Isa::Neon];

impl Isa {
    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
            Isa::Neon => "neon",
        }
    }

    /// Whether this CPU runs the path.
    pub fn available(self) -> bool {
        match self {
            Isa::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
                    && std::arch::is_x86_feature_detected!("avx512vl")
            }
            #[cfg(target_arch = "aarch64")]
            Isa::Neon => true,
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// Every path this CPU runs, narrowest first.
    pub fn on_this_cpu() -> Vec<Isa> {
        ALL.into_iter().filter(|i| i.available()).collect()
    }

    /// The widest path this CPU runs.
    pub fn widest() -> Isa {
        *Isa::on_this_cpu()
            .last()
            .expect("the scalar path runs anywhere")
    }

    /// The path `HFSWEEP_CPU_ISA`'s value names, or why it cannot run here.
    pub fn parse(value: &str) -> Result<Isa, String> {
        let names = || {
            Isa::on_this_cpu()
                .iter()
                .map(|i| i.name())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let isa = ALL.into_iter().find(|i| i.name() == value).ok_or_else(|| {
            format!(
                "{VARIABLE}={value:?} is not an instruction set; use one of scalar, avx2, avx512, \
                 neon (this CPU runs {}), or unset it to take the widest",
                names()
            )
        })?;
        if !isa.available() {
            return Err(format!(
                "{VARIABLE}={value}: this CPU cannot run it; it runs {}",
                names()
            ));
        }
        Ok(isa)
    }

    /// The path in use: `HFSWEEP_CPU_ISA`'s, else the widest; read once.
    pub fn chosen() -> Result<Isa, String> {
        static CHOSEN: OnceLock<Result<Isa, String>> = OnceLock::new();
        CHOSEN
            .get_or_init(|| match std::env::var(VARIABLE) {
                Ok(value) if !value.is_empty() => Isa::parse(&value),
                _ => Ok(Isa::widest()),
            })
            .clone()
    }

    /// [`Isa::chosen`], for the hot loops, once `backend::select` has
    /// refused a bad `HFSWEEP_CPU_ISA` before any work.
    pub fn in_use() -> Isa {
        Isa::chosen().unwrap_or_else(|e| panic!("{e}"))
    }

    /// How `devices` and `bench` say which path runs.
    pub fn describe() -> String {
        let names: Vec<_> = Isa::on_this_cpu().iter().map(|i| i.name()).collect();
        match Isa::chosen() {
            Ok(isa) => format!(
                "{} (this CPU runs {}; {VARIABLE} forces one)",
                isa.name(),
                names.join(", ")
            ),
            Err(e) => e,
        }
    }
}

/// Work compiled once per path: `run` is `#[inline(always)]` in every
/// implementation, so that it and what it inlines are compiled into each
/// path's entry with that path's features.
pub trait Kernel {
    type Out;
    fn run(self) -> Self::Out;
}

/// Runs `kernel` on path `isa`, which must be available (`Isa::chosen`
/// checks it).
#[inline(always)]
pub fn dispatch<K: Kernel>(isa: Isa, kernel: K) -> K::Out {
    assert!(
        isa.available(),
        "{} is not available on this CPU",
        isa.name()
    );
    match isa {
        // SAFETY: this CPU has AVX2, as asserted.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { avx2(kernel) },
        // SAFETY: this CPU has AVX-512 F, BW, DQ and VL, as asserted.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { avx512(kernel) },
        _ => kernel.run(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<K: Kernel>(kernel: K) -> K::Out {
    kernel.run()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
unsafe fn avx512<K: Kernel>(kernel: K) -> K::Out {
    kernel.run()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_unknown_or_absent_ones_are_refused() {
        for isa in Isa::on_this_cpu() {
            assert_eq!(Isa::parse(isa.name()), Ok(isa));
        }
        let e = Isa::parse("sse9").unwrap_err();
        assert!(
            e.contains("HFSWEEP_CPU_ISA=\"sse9\"") && e.contains("scalar, avx2"),
            "{e}"
        );
        if let Some(absent) = ALL.into_iter().find(|i| !i.available()) {
            let e = Isa::parse(absent.name()).unwrap_err();
            assert!(e.contains("this CPU cannot run it"), "{e}");
        }
        assert!(Isa::Scalar.available());
        assert_eq!(Isa::on_this_cpu()[0], Isa::Scalar);
    }
}
