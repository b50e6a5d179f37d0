//! TRAINERS.md §B: the ways the agent may use the feedback it receives, one
//! file per rule here and one in `shaders/rules/`, twins of the same shape.
//! The dense and lazy methods and both kernels call a rule's hooks in the
//! order of Algorithm 1 and never name a rule; the table at the end of this
//! file makes the enum, the names, the WGSL constants and the dispatch.
//!
//! A trial keeps its rule's own state in one vector of floats (`own`): a
//! head of `HEAD` floats for the whole trial, then one slot of `WIDTH` floats
//! per feature. The CPU's states and the kernels' `rule_state` buffer hold it
//! alike, so a reward-only trial carries none.

pub mod coach;
pub mod reward;
pub mod tamer;

use super::feedback::Trainer;
use super::learn::Update;
use super::params::Params;
use super::Model;

/// A feedback-use rule: its constants for one trial and its hooks, in the
/// order Algorithm 1 calls them. Each hook's default is "nothing": a rule
/// states only what it does.
pub trait Rule: Sized + Constants {
    /// The rule's `feedback_model` value.
    const NAME: &'static str;
    /// Floats the rule keeps per trial, ahead of its per-feature slots.
    const HEAD: usize = 0;
    /// Floats the rule keeps per feature.
    const WIDTH: usize = 0;
    /// How many of a slot's first floats are weights: written where they
    /// change, so current in both methods. The rest are traces, which the
    /// lazy method keeps as of the feature's step τ.
    const WEIGHTS: usize = 0;
    /// Whether [`Rule::learn`] does anything: a method skips the call,
    /// and the dense method's loop over every feature stays vectorised.
    const LEARNS: bool = false;
    /// Whether the policy stage sums the first float of s_t's slots (for
    /// TAMER, uᵀx(s_t)) and hands it to [`Rule::shaping`].
    const READS: bool = false;

    /// The WGSL constants its file reads, from their Rust twins.
    fn wgsl_constants() -> String {
        String::new()
    }

    /// Its constants from a trial's parameters; `m` is the number of active features.
    fn new(p: &Params, m: f32) -> Self;

    /// Checks what no single range of its parameters can. Returns the key
    /// to blame and the message.
    fn validate(_p: &Params) -> Result<(), (&'static str, String)> {
        Ok(())
    }

    /// The decay of its own traces, λ, which the lazy method follows with
    /// the sums A_h = Σ h_u·λ^(u−τ); 0 for a rule without traces.
    fn decay(&self) -> f32 {
        0.0
    }

    /// The steps `after` credits each feedback to, each a walk of that
    /// step's features (0 for a rule that credits none).
    fn credited_steps(&self) -> u32 {
        0
    }

    /// How much dearer than a plain step one of its steps is on average,
    /// for the GPU's first dispatch size (`p_feedback` is the trainer's): a
    /// step that credits feedback (a share p_feedback of steps) to n steps
    /// touches 2·n·m records more than the 4·m of a plain step.
    fn cost(&self, p_feedback: f32) -> f32 {
        1.0 + p_feedback * self.credited_steps() as f32 / 2.0
    }

    /// Its head before step 0, given s_0 (its slots start at zero).
    fn start(&self, _head: &mut [f32], _s0: [f32; 2]) {}

    /// §5 and TRAINERS.md §B: H_{t+1} and what the feedback adds to the
    /// reward, from H_t, the feedback h_{t+1} received after step t, the
    /// sum `read` of s_t's slots (when `READS`) and the applied action â_t.
    fn shaping(
        &self,
        trainer: &Trainer,
        human: f32,
        feedback: f32,
        read: f32,
        applied: f32,
    ) -> [f32; 2];

    /// Its step per unit of its traces at this step ([`Update::step_rule`]).
    fn step(&self, _feedback: f32) -> f32 {
        0.0
    }

    /// §4.4–6 at one feature whose x is `x`: its slot, and (w_μ, w_σ) after
    /// the actor's own update.
    #[inline(always)]
    fn learn(&self, _slot: &mut [f32], _w: &mut [f32; 2], _u: &Update, _x: f32) {}

    /// The lazy method's fold: what a slot as of τ adds to (w_μ, w_σ) given
    /// the sum `a_h` since τ. It leaves v as it is: the GPU's lazy kernel
    /// reads V(s_{t+1}) off records whose catch-up it has not stored.
    #[inline(always)]
    fn fold(&self, _slot: &[f32], _a_h: f32, _w: &mut [f32; 3]) {}

    /// The lazy method's catch-up: a slot as of τ after idle steps whose
    /// traces decayed by `pow` = λ^(t − τ − 1).
    #[inline(always)]
    fn idle(&self, _slot: &mut [f32], _pow: f32) {}

    /// The lazy method's settle: a slot once its traces are dropped.
    #[inline(always)]
    fn settle(&self, _slot: &mut [f32]) {}

    /// â_t, once step t's δ is known to be finite.
    fn act(&self, _head: &mut [f32], _t: u32, _applied: f32) {}

    /// After the per-feature updates of step t: `own` is the trial's
    /// state, `s_next` is s_{t+1}, `room` has room for one s's active features.
    fn after(
        &self,
        _model: &Model,
        _own: &mut [f32],
        _t: u32,
        _feedback: f32,
        _s_next: [f32; 2],
        _room: &mut [u32],
    ) {
    }
}

/// A rule's constants as the kernels read them: packed in order into
/// `TrialParams.rule_params`, and a WGSL struct of the rule's type's name
/// that `<rule>_of(p)` unpacks. `constants!` writes both from the rule's
/// struct; a rule without constants takes the defaults (none).
pub trait Constants {
    fn pack(&self) -> [f32; 4] {
        [0.0; 4]
    }

    /// The struct and `fn <rule>_of(p: TrialParams)`, for the rule `rule`.
    fn wgsl(_rule: &str) -> String {
        String::new()
    }
}

/// A rule's struct of constants and its [`Constants`]: at most four fields,
/// each an `f32` or a `u32` (packed as an f32, exact below 2²⁴), a fifth
/// refused when the crate builds.
macro_rules! constants {
    (
        $(#[$meta:meta])*
        pub struct $ty:ident {
            $($(#[$field_meta:meta])* pub $field:ident: $field_ty:ident,)*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug)]
        pub struct $ty {
            $($(#[$field_meta])* pub $field: $field_ty,)*
        }

        const _: () = assert!(
            0 $(+ { let _ = stringify!($field); 1 })* <= 4,
            "a rule packs at most 4 constants: TrialParams.rule_params holds 4"
        );

        impl $crate::model::rules::Constants for $ty {
            fn pack(&self) -> [f32; 4] {
                let mut packed = [0.0f32; 4];
                let values = [$(self.$field as f32),*];
                packed[..values.len()].copy_from_slice(&values);
                packed
            }

            fn wgsl(rule: &str) -> String {
                let fields = [$((stringify!($field), stringify!($field_ty))),*];
                let mut s = format!("struct {} {{\n", stringify!($ty));
                let mut unpacked = Vec::new();
                for (i, (name, ty)) in fields.iter().enumerate() {
                    s += &format!("    {name}: {ty},\n");
                    unpacked.push(match *ty {
                        "u32" => format!("u32(p.rule_params[{i}])"),
                        _ => format!("p.rule_params[{i}]"),
                    });
                }
                s += &format!(
                    "}}\n\nfn {rule}_of(p: TrialParams) -> {} {{\n    return {}({});\n}}\n",
                    stringify!($ty),
                    stringify!($ty),
                    unpacked.join(", ")
                );
                s
            }
        }
    };
}
pub(crate) use constants;

/// Code run on a trial's rule as its own type (`AnyRule::visit`).
pub trait Visit {
    type Out;
    fn visit<R: Rule>(self, rule: &R) -> Self::Out;
}

/// Floats of a trial's own state for a rule with `head` and `width`.
pub fn own_len(head: usize, width: usize, features: usize) -> usize {
    head + width * features
}

/// Feature `i`'s slot in a trial's own state.
#[inline(always)]
pub fn slot_mut<R: Rule>(own: &mut [f32], i: u32) -> &mut [f32] {
    let at = R::HEAD + R::WIDTH * i as usize;
    &mut own[at..at + R::WIDTH]
}

/// Feature `i`'s slot in a trial's own state, to read.
#[inline(always)]
pub fn slot<R: Rule>(own: &[f32], i: u32) -> &[f32] {
    let at = R::HEAD + R::WIDTH * i as usize;
    &own[at..at + R::WIDTH]
}

/// A hook of the WGSL rules: `rule_<name>` dispatches to each rule's
/// `<rule>_<name>`, which a rule's file defines or, where it leaves the hook
/// out, gets as a stub with the trait's default.
struct Hook {
    name: &'static str,
    params: &'static str,
    args: &'static str,
    /// The result's type; empty for none.
    result: &'static str,
    /// The stub's body, as the trait's default does; `None` for a hook
    /// every rule states.
    default: Option<&'static str>,
}

const HOOKS: &[Hook] = &[
    Hook {
        name: "shaping",
        params: "p: TrialParams, human: f32, feedback: f32, read: f32, applied: f32",
        args: "p, human, feedback, read, applied",
        result: "vec2<f32>",
        default: None,
    },
    Hook {
        name: "step",
        params: "p: TrialParams, feedback: f32",
        args: "p, feedback",
        result: "f32",
        default: Some("return 0.0;"),
    },
    Hook {
        name: "learn",
        params: "p: TrialParams, slot: ptr<function, vec2<f32>>, w: ptr<function, vec2<f32>>, u: Update, x: f32",
        args: "p, slot, w, u, x",
        result: "",
        default: Some(""),
    },
    Hook {
        name: "fold",
        params: "p: TrialParams, slot: vec2<f32>, a_h: f32, w: ptr<function, vec3<f32>>",
        args: "p, slot, a_h, w",
        result: "",
        default: Some(""),
    },
    Hook {
        name: "idle",
        params: "p: TrialParams, slot: vec2<f32>, pow: f32",
        args: "p, slot, pow",
        result: "vec2<f32>",
        default: Some("return slot;"),
    },
    Hook {
        name: "settle",
        params: "p: TrialParams, slot: vec2<f32>",
        args: "p, slot",
        result: "vec2<f32>",
        default: Some("return slot;"),
    },
    Hook {
        name: "act",
        params: "p: TrialParams, trial: u32, t: u32, applied: f32",
        args: "p, trial, t, applied",
        result: "",
        default: Some(""),
    },
    Hook {
        name: "after",
        params: "p: TrialParams, trial: u32, t: u32, feedback: f32, s_next: vec2<f32>, lid: u32",
        args: "p, trial, t, feedback, s_next, lid",
        result: "",
        default: Some(""),
    },
];

impl Hook {
    fn ret(&self) -> String {
        match self.result {
            "" => String::new(),
            ty => format!(" -> {ty}"),
        }
    }

    /// `fn rule_<hook>(…)`: a switch on the trial's rule to `<name>_<hook>`.
    fn dispatch(&self, names: &[&str]) -> String {
        let call = |name: &str| match self.result {
            "" => format!("{name}_{}({});", self.name, self.args),
            _ => format!("return {name}_{}({});", self.name, self.args),
        };
        let head = format!("fn rule_{}({}){}", self.name, self.params, self.ret());
        let mut s = format!("{head} {{\n    switch p.rule {{\n");
        for (n, name) in names.iter().enumerate().skip(1) {
            s += &format!("        case {n}u: {{ {} }}\n", call(name));
        }
        s += &format!("        default: {{ {} }}\n    }}\n}}\n", call(names[0]));
        s
    }

    /// The stub of `rule`'s hook where its file `wgsl` leaves it out.
    fn stub(&self, rule: &str, wgsl: &str) -> String {
        if wgsl.contains(&format!("fn {rule}_{}(", self.name)) {
            return String::new();
        }
        let body = self.default.unwrap_or_else(|| {
            panic!(
                "shaders/rules/{rule}.wgsl must define {rule}_{}: the hook has no default",
                self.name
            )
        });
        let ret = self.ret();
        format!(
            "fn {rule}_{}({}){ret} {{ {body} }}\n",
            self.name, self.params
        )
    }
}

/// `fn rule_<constant>(rule: u32) -> <type>`: a rule's constant by its
/// number, from the constants `<NAME>_<CONSTANT>`.
fn wgsl_constant(names: &[&str], what: &str, ty: &str) -> String {
    let constant = |name: &str| format!("{}_{}", name.to_uppercase(), what.to_uppercase());
    let mut s = format!("fn rule_{what}(rule: u32) -> {ty} {{\n    switch rule {{\n");
    for (n, name) in names.iter().enumerate().skip(1) {
        s += &format!("        case {n}u: {{ return {}; }}\n", constant(name));
    }
    s += &format!(
        "        default: {{ return {}; }}\n    }}\n}}\n",
        constant(names[0])
    );
    s
}

/// The table of rules: each line `name: Type = number`, the number the
/// kernels read. A rule is its two files, one line here, its tests and its
/// docs (docs/ARCHITECTURE.md).
macro_rules! rules {
    ($d:tt $($name:ident: $ty:ident = $n:literal),* $(,)?) => {
        /// Every rule's `feedback_model` value, in the order of their numbers.
        pub const NAMES: &[&str] = &[$(stringify!($name)),*];

        /// Every rule's WGSL file, in the table's order.
        pub const WGSL_FILES: &[&str] = &[
            $(include_str!(concat!("../../../shaders/rules/", stringify!($name), ".wgsl"))),*
        ];

        /// One trial's rule and its constants.
        #[derive(Clone, Debug)]
        pub enum AnyRule {
            $($ty($name::$ty)),*
        }

        /// Runs `$body` with `$r` bound to the trial's rule as its own type,
        /// so that the code is compiled once per rule without a branch on the others.
        macro_rules! with_rule {
            ($d rule:expr, $d r:ident => $d body:expr) => {
                match $d rule {
                    $($crate::model::rules::AnyRule::$ty($d r) => $d body,)*
                }
            };
        }
        pub(crate) use with_rule;

        impl AnyRule {
            /// Runs `visit` on the trial's rule as its own type (for code
            /// outside the crate; inside it, `with_rule!`).
            pub fn visit<V: Visit>(&self, visit: V) -> V::Out {
                with_rule!(self, r => visit.visit(r))
            }

            /// The rule a `feedback_model` value names, with its constants.
            pub fn new(p: &Params, m: f32) -> AnyRule {
                match p.feedback_model {
                    $(stringify!($name) => AnyRule::$ty($name::$ty::new(p, m)),)*
                    other => unreachable!("a checked feedback_model, not {other:?}"),
                }
            }

            /// Checks every rule's relations between parameters.
            pub fn validate(p: &Params) -> Result<(), (&'static str, String)> {
                $($name::$ty::validate(p)?;)*
                Ok(())
            }

            /// The number the kernels read.
            pub fn number(&self) -> u32 {
                match self {
                    $(AnyRule::$ty(_) => $n,)*
                }
            }

            /// The rule's `feedback_model` value.
            pub fn name(&self) -> &'static str {
                with_rule!(self, r => name_of(r))
            }

            /// Floats of its head, of a feature's slot, and a slot's weights.
            pub fn shape(&self) -> [usize; 3] {
                with_rule!(self, r => shape_of(r))
            }

            /// Feature `i`'s slot in a trial's own state.
            pub fn slot<'a>(&self, own: &'a [f32], i: usize) -> &'a [f32] {
                let [head, width, _] = self.shape();
                &own[head + width * i..head + width * (i + 1)]
            }

            /// Whether the rule reads s_t's slots (`Rule::READS`).
            pub fn reads(&self) -> bool {
                with_rule!(self, r => reads_of(r))
            }

            /// Whether the rule keeps traces the lazy method follows ([`traces`]).
            pub fn traces(&self) -> bool {
                with_rule!(self, r => traces_of(r))
            }

            /// Floats of a trial's own state for `features` features.
            pub fn own_len(&self, features: usize) -> usize {
                let [head, width, _] = self.shape();
                own_len(head, width, features)
            }

            /// A trial's own state before step 0, given s_0.
            pub fn start(&self, features: usize, s0: [f32; 2]) -> Vec<f32> {
                let mut own = vec![0.0; self.own_len(features)];
                let head = self.shape()[0];
                with_rule!(self, r => r.start(&mut own[..head], s0));
                own
            }

            /// The weights in a trial's own state (each slot's first
            /// `WEIGHTS` floats), feature by feature: current in both methods.
            pub fn own_weights(&self, own: &[f32]) -> Vec<f32> {
                let [head, width, weights] = self.shape();
                if width == 0 {
                    return Vec::new();
                }
                own[head..]
                    .chunks(width)
                    .flat_map(|slot| slot[..weights].iter().copied())
                    .collect()
            }

            pub fn pack(&self) -> [f32; 4] {
                with_rule!(self, r => r.pack())
            }

            pub fn decay(&self) -> f32 {
                with_rule!(self, r => r.decay())
            }

            pub fn cost(&self, p_feedback: f32) -> f32 {
                with_rule!(self, r => r.cost(p_feedback))
            }

            pub fn credited_steps(&self) -> u32 {
                with_rule!(self, r => r.credited_steps())
            }
        }

        /// The WGSL the table generates: each rule's number, shape and own
        /// constants, and `rule_<hook>` switching to each rule's hook.
        pub fn wgsl() -> String {
            let mut s = String::new();
            $(
                let upper = stringify!($name).to_uppercase();
                s += &format!("const RULE_{upper}: u32 = {}u;\n", $n);
                s += &format!("const {upper}_HEAD: u32 = {}u;\n", <$name::$ty as Rule>::HEAD);
                s += &format!("const {upper}_WIDTH: u32 = {}u;\n", <$name::$ty as Rule>::WIDTH);
                s += &format!("const {upper}_READS: bool = {};\n", <$name::$ty as Rule>::READS);
                s += &format!("const {upper}_TRACES: bool = {};\n", traces::<$name::$ty>());
                s += &<$name::$ty as Rule>::wgsl_constants();
                s += &<$name::$ty as Constants>::wgsl(stringify!($name));
                assert!(
                    <$name::$ty as Rule>::WIDTH <= 2,
                    "the kernels hold a rule's slot in a vec2"
                );
            )*
            let numbers = [$($n),*];
            assert!(
                numbers.iter().enumerate().all(|(i, &n)| i as u32 == n),
                "the rules' numbers count from 0 in the table's order"
            );
            for what in [("head", "u32"), ("width", "u32"), ("reads", "bool"), ("traces", "bool")] {
                s += &wgsl_constant(NAMES, what.0, what.1);
            }
            for hook in HOOKS {
                s += &hook.dispatch(NAMES);
                for (name, file) in NAMES.iter().zip(WGSL_FILES) {
                    s += &hook.stub(name, file);
                }
            }
            s
        }
    };
}

/// Whether rule R keeps traces of its own, which the lazy method follows
/// with the sums A_h.
pub fn traces<R: Rule>() -> bool {
    R::WIDTH > R::WEIGHTS
}

fn name_of<R: Rule>(_: &R) -> &'static str {
    R::NAME
}

fn traces_of<R: Rule>(_: &R) -> bool {
    traces::<R>()
}

fn reads_of<R: Rule>(_: &R) -> bool {
    R::READS
}

fn shape_of<R: Rule>(_: &R) -> [usize; 3] {
    [R::HEAD, R::WIDTH, R::WEIGHTS]
}

rules! { $
    reward: Reward = 0,
    coach: Coach = 1,
    tamer: Tamer = 2,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_and_each_rule_agree_on_its_name() {
        for &name in NAMES {
            let p = Params {
                feedback_model: name,
                ..Params::default()
            };
            assert_eq!(AnyRule::new(&p, 1.0).name(), name);
        }
    }

    #[test]
    fn no_rule_folds_into_v() {
        struct Fold;
        impl Visit for Fold {
            type Out = f32;
            fn visit<R: Rule>(self, rule: &R) -> f32 {
                let slot = [0.5, -0.3];
                let mut w = [1.0, 2.0, 3.0];
                rule.fold(&slot[..R::WIDTH], 2.0, &mut w);
                w[2]
            }
        }
        for &name in NAMES {
            let p = Params {
                feedback_model: name,
                ..Params::default()
            };
            assert_eq!(AnyRule::new(&p, 1.0).visit(Fold), 3.0, "{name}");
        }
    }

    #[test]
    fn a_hook_a_rule_leaves_out_is_the_traits_default() {
        let idle = HOOKS.iter().find(|h| h.name == "idle").unwrap();
        assert_eq!(
            idle.stub("x", "fn x_step("),
            "fn x_idle(p: TrialParams, slot: vec2<f32>, pow: f32) -> vec2<f32> { return slot; }\n"
        );
        assert_eq!(idle.stub("x", "fn x_idle(p: TrialParams"), "");
        // Every hook but shaping has a default, as the trait has.
        let required: Vec<&str> = HOOKS
            .iter()
            .filter(|h| h.default.is_none())
            .map(|h| h.name)
            .collect();
        assert_eq!(required, ["shaping"]);
        assert!(
            wgsl().contains("fn reward_learn("),
            "reward's file leaves learn to its stub"
        );
    }
}
