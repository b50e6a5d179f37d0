//! Every parameter of MODEL.md, with its default and allowed range, stated once.
//!
//! The `params!` table below generates the typed [`Params`] the model reads
//! and the [`SPECS`] registry that sweep files, validation, Parquet columns
//! and documentation read. Registry order is MODEL.md's order.

use std::fmt;

/// A parameter's value as a sweep file gives it (kept in f64 so that Parquet
/// columns show the value the user wrote, not its f32 rounding).
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Int(i64),
    RealList(Vec<f64>),
    IntList(Vec<i64>),
    /// One of a choice parameter's names (the registry's own string).
    Choice(&'static str),
}

impl Value {
    /// A one-number value as a number (a learned key's, docs/PBT.md).
    pub fn number(&self) -> Option<f64> {
        match *self {
            Value::Real(x) => Some(x),
            Value::Int(i) => Some(i as f64),
            _ => None,
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn join(f: &mut fmt::Formatter<'_>, parts: Vec<String>) -> fmt::Result {
            write!(f, "[{}]", parts.join(", "))
        }
        match self {
            Value::Real(x) => f.write_str(&real_text(*x)),
            Value::Int(x) => write!(f, "{x}"),
            Value::RealList(xs) => join(f, xs.iter().map(|&x| real_text(x)).collect()),
            Value::IntList(xs) => join(f, xs.iter().map(i64::to_string).collect()),
            Value::Choice(name) => f.write_str(name),
        }
    }
}

/// A real value as a reader wants it: every digit that tells it apart,
/// and an exponent past sixteen digits (`1e300`, not 301 of them).
pub fn real_text(x: f64) -> String {
    let magnitude = x.abs();
    if magnitude >= 1e16 || (magnitude > 0.0 && magnitude < 1e-9) {
        format!("{x:e}")
    } else {
        x.to_string()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Real,
    Int,
    RealList,
    IntList,
    /// One of a fixed set of names, given as a string.
    Choice,
}

impl Kind {
    pub fn describe(self) -> &'static str {
        match self {
            Kind::Real => "a number",
            Kind::Int => "a whole number",
            Kind::RealList => "a list of numbers",
            Kind::IntList => "a list of whole numbers",
            Kind::Choice => "a string",
        }
    }
}

/// What values a parameter allows: an interval of numbers (for lists, of
/// each element), or one of a set of names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Allowed {
    Range(Range),
    OneOf(&'static [&'static str]),
}

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Allowed::Range(r) => r.fmt(f),
            Allowed::OneOf(names) => {
                let quoted: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
                write!(f, "{}", quoted.join(", "))
            }
        }
    }
}

/// The names a choice parameter allows, for the `params!` table.
pub struct OneOf(pub &'static [&'static str]);

impl OneOf {
    pub const fn allowed(self) -> Allowed {
        Allowed::OneOf(self.0)
    }
}

/// An interval of allowed values (for lists, of each element).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub lo_open: bool,
    pub hi_open: bool,
}

impl Range {
    pub const fn allowed(self) -> Allowed {
        Allowed::Range(self)
    }

    pub const fn closed(lo: f64, hi: f64) -> Range {
        Range {
            lo,
            hi,
            lo_open: false,
            hi_open: false,
        }
    }
    pub const fn closed_open(lo: f64, hi: f64) -> Range {
        Range {
            lo,
            hi,
            lo_open: false,
            hi_open: true,
        }
    }
    pub const fn open_closed(lo: f64, hi: f64) -> Range {
        Range {
            lo,
            hi,
            lo_open: true,
            hi_open: false,
        }
    }
    pub const fn at_least(lo: f64) -> Range {
        Range {
            lo,
            hi: f64::INFINITY,
            lo_open: false,
            hi_open: true,
        }
    }
    pub const fn positive() -> Range {
        Range {
            lo: 0.0,
            hi: f64::INFINITY,
            lo_open: true,
            hi_open: true,
        }
    }
    pub const fn finite() -> Range {
        Range {
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
            lo_open: true,
            hi_open: true,
        }
    }

    pub fn contains(&self, x: f64) -> bool {
        let above = if self.lo_open {
            x > self.lo
        } else {
            x >= self.lo
        };
        let below = if self.hi_open {
            x < self.hi
        } else {
            x <= self.hi
        };
        x.is_finite() && above && below
    }
}

impl Range {
    /// The range a real parameter really has: the model computes in f32, so
    /// an unbounded end stops at f32's largest value.
    pub fn in_f32(self) -> Range {
        let max = f64::from(f32::MAX);
        Range {
            lo: if self.lo == f64::NEG_INFINITY {
                -max
            } else {
                self.lo
            },
            hi: if self.hi == f64::INFINITY {
                max
            } else {
                self.hi
            },
            lo_open: self.lo_open && self.lo.is_finite(),
            hi_open: self.hi_open && self.hi.is_finite(),
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let end = |x: f64| match x {
            f64::INFINITY => "inf".to_string(),
            f64::NEG_INFINITY => "-inf".to_string(),
            x if x.abs() == f64::from(f32::MAX) => format!("{:e}", x as f32),
            x => real_text(x),
        };
        let (lo, hi) = (end(self.lo), end(self.hi));
        let open = if self.lo_open { '(' } else { '[' };
        let close = if self.hi_open { ')' } else { ']' };
        write!(f, "{open}{lo}, {hi}{close}")
    }
}

/// One parameter: its sweep-file key (also its Parquet column), its kind,
/// default, allowed values, the MODEL.md section it belongs to and what it means.
#[derive(Debug)]
pub struct Spec {
    pub name: &'static str,
    pub kind: Kind,
    pub default: DefaultValue,
    pub allowed: Allowed,
    pub section: u8,
    pub doc: &'static str,
}

/// A default in a form that can live in a `const` table.
#[derive(Debug)]
pub enum DefaultValue {
    Real(f64),
    Int(i64),
    RealList(&'static [f64]),
    IntList(&'static [i64]),
    Choice(&'static str),
}

impl Spec {
    /// The values allowed, as a real parameter really has them (`Range::in_f32`).
    pub fn allowed_shown(&self) -> Allowed {
        match (self.kind, self.allowed) {
            (Kind::Real | Kind::RealList, Allowed::Range(r)) => Allowed::Range(r.in_f32()),
            (_, allowed) => allowed,
        }
    }

    pub fn default_value(&self) -> Value {
        match self.default {
            DefaultValue::Real(x) => Value::Real(x),
            DefaultValue::Int(x) => Value::Int(x),
            DefaultValue::RealList(xs) => Value::RealList(xs.to_vec()),
            DefaultValue::IntList(xs) => Value::IntList(xs.to_vec()),
            DefaultValue::Choice(name) => Value::Choice(name),
        }
    }

    /// The interval a numeric parameter's values must lie in.
    pub fn range(&self) -> Option<Range> {
        match self.allowed {
            Allowed::Range(r) => Some(r),
            Allowed::OneOf(_) => None,
        }
    }

    /// A choice parameter's value named `name`, or why there is none.
    pub fn choose(&self, name: &str) -> Result<Value, String> {
        let Allowed::OneOf(names) = self.allowed else {
            return Err(format!("\"{name}\" is not {}", self.kind.describe()));
        };
        if let Some(known) = names.iter().find(|n| **n == name) {
            return Ok(Value::Choice(known));
        }
        let hint = names
            .iter()
            .map(|n| (edit_distance(name, n), *n))
            .min()
            .filter(|(d, _)| *d <= 2)
            .map_or(String::new(), |(_, n)| format!("; did you mean \"{n}\"?"));
        Err(format!(
            "\"{name}\" is not allowed (allowed: {}){hint}",
            self.allowed
        ))
    }

    /// Checks a value of the right kind against the range; the message names the range.
    pub fn check(&self, value: &Value) -> Result<(), String> {
        let range = match (value, self.allowed) {
            (Value::Choice(name), _) => return self.choose(name).map(|_| ()),
            (_, Allowed::Range(r)) => r,
            (v, Allowed::OneOf(_)) => return Err(format!("{v} is not {}", self.kind.describe())),
        };
        let elements: Vec<f64> = match value {
            Value::Real(x) => vec![*x],
            Value::Int(x) => vec![*x as f64],
            Value::RealList(xs) => xs.clone(),
            Value::IntList(xs) => xs.iter().map(|&x| x as f64).collect(),
            Value::Choice(_) => unreachable!("returned above"),
        };
        let is_list = matches!(value, Value::RealList(_) | Value::IntList(_));
        if is_list && elements.is_empty() {
            return Err("the list is empty".into());
        }
        let what = if is_list {
            "each element must lie in"
        } else {
            "allowed range"
        };
        let real = matches!(value, Value::Real(_) | Value::RealList(_));
        let range = if real { range.in_f32() } else { range };
        for x in elements {
            if !range.contains(x) {
                return Err(format!("{value} is out of range ({what} {range})"));
            }
            if !real {
                continue;
            }
            // The model computes in f32 (MODEL.md §7), with subnormals flushed
            // to zero: the value must mean there what it says here.
            let y = x as f32;
            if x != 0.0 && y.abs() < f32::MIN_POSITIVE {
                return Err(format!(
                    "{} is below f32's smallest normal number ({:e}), so the model (f32 arithmetic) would run it as 0; use 0 or a value of at least {:e}",
                    real_text(x),
                    f32::MIN_POSITIVE,
                    f32::MIN_POSITIVE
                ));
            }
            if !range.contains(f64::from(y)) {
                return Err(format!(
                    "{} is {y:e} as the f32 the model uses, out of range ({what} {range})",
                    real_text(x)
                ));
            }
        }
        Ok(())
    }
}

/// The Levenshtein distance between two names, for "did you mean" hints.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

/// Looks a parameter up by its sweep-file key.
pub fn spec(name: &str) -> Option<(usize, &'static Spec)> {
    SPECS.iter().enumerate().find(|(_, s)| s.name == name)
}

/// The default value of every parameter, in registry order.
pub fn defaults() -> Vec<Value> {
    SPECS.iter().map(Spec::default_value).collect()
}

trait FromValue {
    fn from_value(v: &Value) -> Self;
}
impl FromValue for f32 {
    fn from_value(v: &Value) -> f32 {
        match v {
            Value::Real(x) => *x as f32,
            Value::Int(x) => *x as f32,
            other => unreachable!("checked kind: {other:?}"),
        }
    }
}
impl FromValue for u32 {
    fn from_value(v: &Value) -> u32 {
        match v {
            Value::Int(x) => *x as u32,
            other => unreachable!("checked kind: {other:?}"),
        }
    }
}
impl FromValue for Vec<f32> {
    fn from_value(v: &Value) -> Vec<f32> {
        match v {
            Value::RealList(xs) => xs.iter().map(|&x| x as f32).collect(),
            other => unreachable!("checked kind: {other:?}"),
        }
    }
}
impl FromValue for &'static str {
    fn from_value(v: &Value) -> &'static str {
        match v {
            Value::Choice(name) => name,
            other => unreachable!("checked kind: {other:?}"),
        }
    }
}
impl FromValue for Vec<u32> {
    fn from_value(v: &Value) -> Vec<u32> {
        match v {
            Value::IntList(xs) => xs.iter().map(|&x| x as u32).collect(),
            other => unreachable!("checked kind: {other:?}"),
        }
    }
}

macro_rules! params {
    ($( $(#[doc = $doc:literal])+ $name:ident : $kind:ident = $default:expr, $range:expr, section $sec:literal; )+) => {
        /// The model's parameters for one trial, typed as the model reads them (f32 arithmetic, MODEL.md §7).
        #[derive(Clone, Debug, PartialEq)]
        pub struct Params {
            $( $(#[doc = $doc])+ pub $name: params!(@ty $kind), )+
        }

        /// The registry: one entry per parameter, in MODEL.md's order.
        pub const SPECS: &[Spec] = &[
            $( Spec {
                name: stringify!($name),
                kind: Kind::$kind,
                default: DefaultValue::$kind($default),
                allowed: $range.allowed(),
                section: $sec,
                doc: concat!($($doc),+),
            }, )+
        ];

        impl Params {
            /// Builds the typed parameters from values in registry order, already checked.
            pub fn from_values(values: &[Value]) -> Params {
                assert_eq!(values.len(), SPECS.len(), "one value per parameter");
                let mut it = values.iter();
                Params { $( $name: FromValue::from_value(it.next().unwrap()), )+ }
            }
        }
    };
    (@ty Real) => { f32 };
    (@ty Int) => { u32 };
    (@ty RealList) => { Vec<f32> };
    (@ty IntList) => { Vec<u32> };
    (@ty Choice) => { &'static str };
}

params! {
    /// Lower joint limit θ_lo of the right elbow, rad.
    theta_lo: Real = 0.0349, Range::finite(), section 1;
    /// Upper joint limit θ_hi of the right elbow, rad.
    theta_hi: Real = 1.5446, Range::finite(), section 1;
    /// Amplitude A of the left arm's motion θ*(t) = c + A·sin(2πt/P), rad.
    amplitude: Real = 0.6, Range::at_least(0.0), section 1;
    /// Period P of the left arm's motion, steps.
    period: Real = 200.0, Range::positive(), section 1;
    /// Largest applied displacement per step, rad: clip(a, −clip, clip).
    action_clip: Real = 0.1, Range::positive(), section 1;
    /// Δθ_max: tracking error below which the MDP reward is 1, rad.
    error_threshold: Real = 0.1, Range::positive(), section 1;
    /// Electromechanical lead L of the EMG over the posture, steps.
    emg_lead: Int = 2, Range::closed(0.0, 1e6), section 2;
    /// Resting tone of every EMG channel's envelope.
    emg_tone: Real = 0.05, Range::at_least(0.0), section 2;
    /// Gains of the four flexor channels on flexion, mirrored by the four extensor channels on extension.
    emg_gains: RealList = &[1.0, 0.8, 0.6, 0.4], Range::at_least(0.0), section 2;
    /// Gain of every channel on the opposite muscle's drive.
    emg_crosstalk: Real = 0.1, Range::at_least(0.0), section 2;
    /// β of the EMG's exponential moving average, per raw sample.
    emg_beta: Real = 0.05, Range::open_closed(0.0, 1.0), section 2;
    /// S: raw EMG samples per control step.
    samples_per_step: Int = 6, Range::closed(1.0, 1000.0), section 2;
    /// Steps of the calibration run from which each trial's PCA is computed.
    calibration_steps: Int = 400, Range::closed(2.0, 1e7), section 2;
    /// Grid resolutions n of the tile coder, one group of tilings each.
    tile_resolutions: IntList = &[5, 8, 12, 20], Range::closed(1.0, 1000.0), section 3;
    /// T: tilings per resolution.
    tilings: Int = 25, Range::closed(1.0, 1000.0), section 3;
    /// Discount γ.
    gamma: Real = 0.9, Range::closed(0.0, 1.0), section 4;
    /// Actor trace decay λ_w.
    lambda_w: Real = 0.3, Range::closed(0.0, 1.0), section 4;
    /// Critic trace decay λ_v.
    lambda_v: Real = 0.7, Range::closed(0.0, 1.0), section 4;
    /// Critic step size before division by m: α_v = alpha_v / m.
    alpha_v: Real = 0.1, Range::at_least(0.0), section 4;
    /// Actor mean step size before division by m: α_μ = alpha_mu / m.
    alpha_mu: Real = 0.01, Range::at_least(0.0), section 4;
    /// Actor spread step size before division by m: α_σ = alpha_sigma / m.
    alpha_sigma: Real = 0.01, Range::at_least(0.0), section 4;
    /// Lower bound σ_min of the policy's standard deviation.
    sigma_min: Real = 0.01, Range::positive(), section 4;
    /// P(feedback): probability that the human gives feedback after a step.
    p_feedback: Real = 0.0, Range::closed(0.0, 1.0), section 5;
    /// P(correct): probability that a given feedback is the correct one.
    p_correct: Real = 1.0, Range::closed(0.0, 1.0), section 5;
    /// Decay with which each feedback is carried forward: H ← smear·H + scale·h.
    smear: Real = 0.0, Range::closed_open(0.0, 1.0), section 5;
    /// Scale β of each human feedback.
    feedback_scale: Real = 1.0, Range::at_least(0.0), section 5;
    /// ε: a change of the error smaller than this (rad) the trainer cannot see, and gives no feedback.
    perception_threshold: Real = 0.0, Range::at_least(0.0), section 5;
    /// d: steps by which each feedback arrives late; with the jitter, d + j ≤ 63.
    feedback_delay: Int = 0, Range::closed(0.0, 63.0), section 5;
    /// j: each feedback arrives d + k steps late, k drawn uniformly from {0, …, j}.
    delay_jitter: Int = 0, Range::closed(0.0, 63.0), section 5;
    /// k: the trainer judges whether the arm is closer to where the target now is than it was k steps ago (TRAINERS.md §E); 1 is the last step alone.
    trainer_horizon: Int = 1, Range::closed(1.0, 63.0), section 5;
    /// τ, rad: a Boltzmann-rational trainer believes +1 correct with probability σ(Δ/τ); 0 is the sign of Δ.
    trainer_noise: Real = 0.0, Range::at_least(0.0), section 5;
    /// Mean spell, in steps, for which the trainer stays attentive; 0: always attentive.
    attention_on: Real = 0.0, Range::at_least(0.0), section 5;
    /// Mean spell, in steps, for which an inattentive trainer stays silent; at least 1 when attention_on is set.
    attention_off: Real = 0.0, Range::at_least(0.0), section 5;
    /// T, steps: a tiring trainer gives feedback about step t with probability P(feedback)·2^(−t/T); 0: never tires.
    feedback_half_life: Real = 0.0, Range::at_least(0.0), section 5;
    /// How the agent uses the feedback it receives: as reward (the paper), as the actor's advantage (COACH), or through a learned model of the human's reward (TAMER).
    feedback_model: Choice = "reward", OneOf(crate::model::rules::NAMES), section 5;
    /// λ_c: decay of COACH's actor traces z_μ and z_σ.
    coach_lambda: Real = 0.9, Range::closed_open(0.0, 1.0), section 5;
    /// COACH's step size before division by m: α_c = alpha_coach / m.
    alpha_coach: Real = 0.01, Range::at_least(0.0), section 5;
    /// [lo, hi]: the delays, in steps, over which TAMER spreads each feedback's credit; lo ≤ hi.
    tamer_window: IntList = &[7, 20], Range::closed(0.0, 63.0), section 5;
    /// TAMER's step size before division by m: α_T = alpha_tamer / m.
    alpha_tamer: Real = 0.1, Range::at_least(0.0), section 5;
}

/// The latest a feedback may arrive, d + j steps (TRAINERS.md §A): a trial
/// keeps the feedback on its way in a ring of one more slot than that.
pub const MAX_LATENESS: u32 = 63;

/// The longest hindsight k (TRAINERS.md §E): a trial keeps θ of the last
/// steps in a ring of one more slot than that.
pub const MAX_HORIZON: u32 = 63;

/// The largest tile coder a trial may have (features); beyond it a dense
/// trial would need more than a gigabyte.
pub const MAX_FEATURES: u64 = 1 << 26;

impl Params {
    /// Checks what no single range can: relations between parameters.
    /// Returns the key to blame and the message.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.theta_lo >= self.theta_hi {
            return Err((
                "theta_hi",
                format!(
                    "theta_hi = {} must be above theta_lo = {}",
                    self.theta_hi, self.theta_lo
                ),
            ));
        }
        if self.emg_gains.len() != 4 {
            return Err((
                "emg_gains",
                format!(
                    "needs exactly 4 gains (one per flexor channel), got {}",
                    self.emg_gains.len()
                ),
            ));
        }
        if self.feedback_delay + self.delay_jitter > MAX_LATENESS {
            return Err((
                "delay_jitter",
                format!(
                    "feedback_delay = {} plus delay_jitter = {} is {}; at most {MAX_LATENESS} steps are allowed",
                    self.feedback_delay,
                    self.delay_jitter,
                    self.feedback_delay + self.delay_jitter
                ),
            ));
        }
        if self.attention_on > 0.0 && self.attention_on < 1.0 {
            return Err((
                "attention_on",
                format!(
                    "{} is a mean spell of under one step; allowed: 0 (always attentive) or at least 1",
                    self.attention_on
                ),
            ));
        }
        if self.attention_on > 0.0 && self.attention_off < 1.0 {
            return Err((
                "attention_off",
                format!(
                    "{} with attention_on = {}: an inattentive spell lasts at least 1 step; set attention_off ≥ 1",
                    self.attention_off, self.attention_on
                ),
            ));
        }
        crate::model::rules::AnyRule::validate(self)?;
        if self.tile_resolutions.len() > 64 {
            return Err(("tile_resolutions", "at most 64 resolutions".into()));
        }
        let features =
            crate::model::tiles::Layout::new(&self.tile_resolutions, self.tilings).features as u64;
        if features > MAX_FEATURES {
            return Err((
                "tile_resolutions",
                format!(
                    "this layout has {features} features; at most {MAX_FEATURES} are allowed (lower tilings or the resolutions)"
                ),
            ));
        }
        Ok(())
    }
}

impl Default for Params {
    fn default() -> Params {
        Params::from_values(&defaults())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_in_range_and_valid() {
        for s in SPECS {
            s.check(&s.default_value())
                .unwrap_or_else(|e| panic!("{}: {e}", s.name));
        }
        Params::default().validate().unwrap();
    }

    #[test]
    fn names_are_unique() {
        for (i, s) in SPECS.iter().enumerate() {
            assert_eq!(spec(s.name).unwrap().0, i, "{} appears twice", s.name);
        }
    }

    #[test]
    fn a_choice_takes_its_names_and_suggests_the_nearest() {
        let model = spec("feedback_model").unwrap().1;
        assert_eq!(model.choose("coach"), Ok(Value::Choice("coach")));
        assert_eq!(model.default_value(), Value::Choice("reward"));
        model.check(&Value::Choice("tamer")).unwrap();
        let e = model.choose("tamr").unwrap_err();
        assert!(e.contains("did you mean \"tamer\"?"), "{e}");
        assert!(
            e.contains("(allowed: \"reward\", \"coach\", \"tamer\")"),
            "{e}"
        );
        assert!(!model
            .choose("quadratic")
            .unwrap_err()
            .contains("did you mean"));
        assert!(model.check(&Value::Real(1.0)).is_err());
        assert_eq!(
            model.allowed.to_string(),
            "\"reward\", \"coach\", \"tamer\""
        );
        assert_eq!(Value::Choice("coach").to_string(), "coach");
    }

    #[test]
    fn ranges_print_as_intervals() {
        assert_eq!(Range::closed_open(0.0, 1.0).to_string(), "[0, 1)");
        assert_eq!(Range::positive().to_string(), "(0, inf)");
        assert!(!Range::closed_open(0.0, 1.0).contains(1.0));
        assert!(!Range::finite().contains(f64::NAN));
    }
}
