//! How a summary counts diverged and failed trials (`--failures`,
//! `--fail-above`) and says so, which tests it compares cells with
//! (`--test`), and the checks of their list flags.

use crate::sweep::InputError;

/// What a diverged trial counts as (`--failures`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Failures {
    /// Left out of every statistic, and counted where it is.
    Exclude,
    /// +∞: above every finite error, for the median and the rank tests;
    /// a mean over it is +∞.
    Worst,
    /// This final error (e.g. 0.382, the motionless arm's).
    AsError(f64),
}

/// The largest error `as-error=X` takes: the sums of squares of any count
/// of trials a sweep can hold (below 2⁵³) stay finite. (A final error is
/// an angle in radians: any sensible X is far below.)
const MOST_AS_ERROR: f64 = 1e100;

impl std::str::FromStr for Failures {
    type Err = String;
    fn from_str(s: &str) -> Result<Failures, String> {
        let bad = || {
            format!("{s:?} is not allowed (allowed: exclude, worst, as-error=X with X a number in [0, {MOST_AS_ERROR:e}], such as as-error=0.382)")
        };
        match s.trim() {
            "exclude" => Ok(Failures::Exclude),
            "worst" => Ok(Failures::Worst),
            other => match other.strip_prefix("as-error=").map(str::parse::<f64>) {
                Some(Ok(x)) if (0.0..=MOST_AS_ERROR).contains(&x) => Ok(Failures::AsError(x)),
                _ => Err(bad()),
            },
        }
    }
}

impl std::fmt::Display for Failures {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            Failures::Exclude => write!(f, "exclude"),
            Failures::Worst => write!(f, "worst"),
            Failures::AsError(x) => write!(f, "as-error={x}"),
        }
    }
}

/// Which family of tests compares a cell with the control (`--test`): on
/// the means (Welch, or the paired t-test where the cell is paired with the
/// control) or on the ranks (Mann–Whitney, or Wilcoxon's signed-rank test).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Test {
    #[default]
    T,
    Rank,
}

/// How a summary counts failures and compares cells.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    pub failures: Failures,
    pub test: Test,
    /// The final error above which a trial that ran all its steps fails
    /// (`--fail-above`), in place of the judgement the trials table holds.
    pub fail_above: Option<f64>,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            failures: Failures::Exclude,
            test: Test::T,
            fail_above: None,
        }
    }
}

/// `--fail-above`'s value: a final error in (0, MOST_FAIL_ABOVE] rad.
pub fn fail_above(x: f64) -> Result<f64, InputError> {
    use crate::sweep::MOST_FAIL_ABOVE;
    match x > 0.0 && x <= MOST_FAIL_ABOVE {
        true => Ok(x),
        false => Err(InputError::new(format!(
            "fail_above: {x} is out of range (allowed: a final error in (0, {MOST_FAIL_ABOVE}] rad)"
        ))),
    }
}

impl Failures {
    /// What a trial's final error (`None`: it diverged) counts as, if anything.
    pub(super) fn counts(self, error: Option<f64>) -> Option<f64> {
        match (error, self) {
            (Some(e), _) => Some(e),
            (None, Failures::Exclude) => None,
            (None, Failures::Worst) => Some(f64::INFINITY),
            (None, Failures::AsError(x)) => Some(x),
        }
    }
}

impl Options {
    /// The options by the names `--failures`, `--test` and `--fail-above` take, for callers
    /// without the command line's parser (Python); the message names the
    /// argument.
    pub fn parse(
        failures: &str,
        test: &str,
        fail_above: Option<f64>,
    ) -> Result<Options, InputError> {
        let failures = failures
            .parse()
            .map_err(|e| InputError::new(format!("failures: {e}")))?;
        let test = crate::error::one_of("test", test)?;
        let fail_above = fail_above.map(self::fail_above).transpose()?;
        Ok(Options {
            failures,
            test,
            fail_above,
        })
    }
}

impl super::Summary {
    /// How many trials diverged or failed, what failed means and what they
    /// count as: said wherever one did, so that no mean hides them.
    pub(super) fn failures_note(&self, sweep: &crate::sweep::Sweep) -> Option<String> {
        let rule = match self.options.fail_above {
            Some(x) => crate::model::failure::rule(&format!("{x} rad (--fail-above)")),
            None => sweep.failure_rule(),
        };
        let diverged: usize = self.cells.iter().map(|c| c.diverged).sum();
        let failed: usize = self.cells.iter().map(|c| c.failed).sum();
        let total: usize = self.cells.iter().map(|c| c.trials.len()).sum();
        let cells = self
            .cells
            .iter()
            .filter(|c| c.diverged + c.failed > 0)
            .count();
        let lost = match (diverged, failed) {
            (0, 0) => return None,
            (d, 0) => format!("{} of {total} diverged", crate::output::plural(d, "trial")),
            (0, f) => format!(
                "{} of {total} failed ({rule})",
                crate::output::plural(f, "trial")
            ),
            (d, f) => format!(
                "{} of {total} diverged and {f} failed ({rule})",
                crate::output::plural(d, "trial")
            ),
        };
        let counted = match self.options.failures {
            Failures::Exclude => "excluded from n, the means and the tests (the `diverged` and `failed` columns count them; --failures worst or as-error=X counts them)".to_string(),
            Failures::Worst => "counted as the worst error (+∞): a cell's mean is +∞ where one is; its median and the rank tests (--test rank) rank it last".to_string(),
            Failures::AsError(x) => format!("counted as a final error of {x} (--failures as-error={x})"),
        };
        let most = match 2 * failed >= total {
            true => "; most failed: short trials may still be learning (--fail-above X judges them by another error)",
            false => "",
        };
        Some(format!(
            "{lost}, in {}: {counted}{most}",
            crate::output::plural(cells, "cell")
        ))
    }
}

/// Refuses a list flag that names a key twice (`--by p_feedback,p_feedback`).
pub fn named_once(flag: &str, keys: &[String]) -> Result<(), InputError> {
    if keys.iter().any(String::is_empty) {
        return Err(InputError::new(format!(
            "{flag} `{}` has an empty name: give the keys separated by commas, as {flag} p_feedback,smear",
            keys.join(",")
        )));
    }
    for (i, key) in keys.iter().enumerate() {
        if keys[..i].contains(key) {
            return Err(InputError::new(format!(
                "{flag} names `{key}` twice; name each key once"
            )));
        }
    }
    Ok(())
}
