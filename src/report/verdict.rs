//! A claim of the paper and its verdict beside ours (`claims` judges
//! them), and the claims of each level as the table `hfsweep claims`
//! prints and Python reads.

use crate::table::{self, batch::Columns};
use arrow_array::cast::AsArray;
use arrow_array::types::Float64Type;
use arrow_array::{Array, RecordBatch};

/// One of the paper's claims with our numbers and whether they agree.
#[derive(Clone, Debug)]
pub struct Claim {
    /// A short name for tables and files: `control`, `best`, `helps`,
    /// `worst`, `p_feedback`, `p_correct`, `smear`.
    pub key: &'static str,
    pub claim: &'static str,
    pub paper: String,
    pub ours: String,
    pub verdict: Verdict,
    /// The number the verdict rests on (docs/EXPLAIN.md states each).
    pub statistic: f64,
}

impl Claim {
    pub fn holds(&self) -> bool {
        self.verdict.holds()
    }
}

/// What a claim's numbers say, beside the paper's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// A mean within two combined standard errors of the paper's.
    Agrees,
    Differs,
    NoData,
    Reproduced,
    NotReproduced,
    /// The paper's worst condition is ours too.
    AlsoOurWorst,
    NotOurWorst,
}

impl Verdict {
    pub fn holds(self) -> bool {
        matches!(
            self,
            Verdict::Agrees | Verdict::Reproduced | Verdict::AlsoOurWorst
        )
    }

    pub(super) fn of(holds: bool) -> Verdict {
        match holds {
            true => Verdict::Reproduced,
            false => Verdict::NotReproduced,
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Agrees => "agrees (within 2 combined SE)",
            Verdict::Differs => "differs",
            Verdict::NoData => "no data",
            Verdict::Reproduced => "reproduced",
            Verdict::NotReproduced => "not reproduced",
            Verdict::AlsoOurWorst => "reproduced: also our worst",
            Verdict::NotOurWorst => "not reproduced: not our worst",
        })
    }
}

/// Why the claims do not apply to a sweep (or to a level of `--by`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NotCompared(pub String);

impl std::fmt::Display for NotCompared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The claims of a sweep, or why they do not apply to it.
pub type Claims = Result<Vec<Claim>, NotCompared>;

/// The claims of each combination of levels of the keys `by` (one, of no
/// keys, without `--by`): a column per key of `by`, then `claim`, `holds`,
/// `statistic`, `verdict`, `paper`, `ours`; a level the claims do not apply
/// to is one row whose verdict says why, its `holds` and `statistic` null.
pub fn batch(levels: &[(Vec<String>, Claims)], by: &[String]) -> RecordBatch {
    // Each row: its level, and its claim (none where not compared).
    let rows: Vec<(&Vec<String>, Result<&Claim, &NotCompared>)> = levels
        .iter()
        .flat_map(|(level, claims)| match claims {
            Ok(claims) => claims.iter().map(|c| (level, Ok(c))).collect::<Vec<_>>(),
            Err(why) => vec![(level, Err(why))],
        })
        .collect();
    let mut c = Columns::default();
    for (i, key) in by.iter().enumerate() {
        let values: Vec<Option<&String>> = rows.iter().map(|(l, _)| Some(&l[i])).collect();
        c.param(key, &values);
    }
    let claim = |f: fn(&Claim) -> String| {
        rows.iter()
            .map(move |(_, r)| Some(r.map_or(String::new(), f)))
    };
    c.text("claim", claim(|c| c.key.to_string()));
    c.boolean("holds", rows.iter().map(|(_, r)| r.ok().map(Claim::holds)));
    c.number(
        "statistic",
        rows.iter().map(|(_, r)| r.ok().map(|c| c.statistic)),
    );
    c.text(
        "verdict",
        rows.iter().map(|(_, r)| {
            Some(match r {
                Ok(c) => c.verdict.to_string(),
                Err(why) => format!("not compared: {why}"),
            })
        }),
    );
    c.text("paper", claim(|c| c.paper.clone()));
    c.text("ours", claim(|c| c.ours.clone()));
    c.batch(Default::default())
}

/// The claims as the terminal shows them: the level, claim, holds,
/// statistic and verdict (the paper's numbers and ours are long).
pub fn text(batch: &RecordBatch, by: &[String]) -> String {
    let schema = batch.schema();
    let keep = batch.num_columns() - 2;
    let mut table = vec![schema.fields()[..keep]
        .iter()
        .map(|f| f.name().clone())
        .collect::<Vec<_>>()];
    table.extend((0..batch.num_rows()).map(|row| {
        (0..keep)
            .map(|c| {
                let (field, array) = (schema.field(c), batch.column(c));
                match (
                    field.name().as_str(),
                    array.as_primitive_opt::<Float64Type>(),
                ) {
                    ("statistic", Some(x)) if !x.is_null(row) => statistic(x.value(row)),
                    _ => table::batch::text(field, array, row).unwrap_or_default(),
                }
            })
            .collect()
    }));
    let left: Vec<usize> = (0..=by.len()).chain([keep - 1]).collect();
    table::aligned(&table, &left, "")
}

/// A statistic for reading: four decimals, or two significant digits in
/// exponent form when smaller than 10⁻³ (a p-value).
pub fn statistic(x: f64) -> String {
    match x.abs() {
        a if a != 0.0 && a < 1e-3 => format!("{x:.2e}"),
        _ => format!("{x:.4}"),
    }
}
