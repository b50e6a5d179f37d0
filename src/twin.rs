//! The structs the CPU and the kernels share, declared once in Rust: each is
//! a `#[repr(C)]` struct whose WGSL twin `twin_struct!` writes, field for
//! field, into every shader module. A twin may hold another (the model's
//! parts in `TrialParams`). tests/layout.rs reflects the WGSL with naga and
//! checks every field's offset and each size against Rust's. It imports
//! nothing of the crate, so the model and the backends both declare twins.

/// A Rust type's WGSL spelling.
pub trait WgslType {
    fn wgsl() -> String;
}

impl WgslType for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
}

impl WgslType for f32 {
    fn wgsl() -> String {
        "f32".into()
    }
}

impl<T: WgslType, const N: usize> WgslType for [T; N] {
    fn wgsl() -> String {
        format!("array<{}, {N}>", T::wgsl())
    }
}

/// A struct with a WGSL twin.
pub trait Twin {
    const NAME: &'static str;
    /// Each field's name, offset in bytes and WGSL type.
    fn fields() -> Vec<(&'static str, usize, String)>;

    /// The WGSL declaration.
    fn wgsl() -> String {
        let fields: String = Self::fields()
            .iter()
            .map(|(name, _, ty)| format!("    {name}: {ty},\n"))
            .collect();
        format!("struct {} {{\n{fields}}}\n", Self::NAME)
    }
}

/// A `#[repr(C)]`, `Pod` struct and its WGSL twin. A field may give its
/// WGSL type (`s: [f32; 2] as "vec2<f32>"`) where the shaders read it as a
/// vector; tests/layout.rs checks that the offsets still agree.
macro_rules! twin_struct {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $($(#[$field_meta:meta])* $vis:vis $field:ident: $ty:ty $(as $wgsl:literal)?),* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $($(#[$field_meta])* $vis $field: $ty),*
        }

        impl $crate::twin::WgslType for $name {
            fn wgsl() -> String {
                stringify!($name).into()
            }
        }

        impl $crate::twin::Twin for $name {
            const NAME: &'static str = stringify!($name);

            fn fields() -> Vec<(&'static str, usize, String)> {
                vec![$((
                    stringify!($field),
                    std::mem::offset_of!($name, $field),
                    $crate::twin::twin_struct!(@ty $ty $(, $wgsl)?),
                )),*]
            }
        }
    };
    (@ty $ty:ty) => {
        <$ty as $crate::twin::WgslType>::wgsl()
    };
    (@ty $ty:ty, $wgsl:literal) => {
        String::from($wgsl)
    };
}
pub(crate) use twin_struct;
