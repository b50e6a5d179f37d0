//! docs/PBT.md's control task, sweeps/pbt-control.toml as it ships: where
//! a grid's best constant α_μ is known, a population's best schedule
//! replayed on fresh trials is within noise of the grid's best replayed, at
//! under 40 % of the grid's trial-steps. (At 3 000 steps the best α_μ is the
//! grid's largest, at the end of the population's range too, and four
//! decisions do not reach it: the task needs its 10 000 steps.)

mod common;

use common::{hfsweep, scratch};

#[test]
fn a_replayed_schedule_is_within_noise_of_the_grids_best_at_a_third_of_its_cost() {
    let out = scratch("pbt-control");
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/sweeps/pbt-control.toml");
    let out = out.to_str().unwrap();
    hfsweep(&["run", file, "--out", out, "--backend", "cpu"]);

    // Trial-steps: every trial runs all its steps (no rungs, no divergence).
    let trials =
        hfsweep::output::read_table(std::path::Path::new(out), hfsweep::output::TRIALS).unwrap();
    let mut per_group = std::collections::BTreeMap::<String, usize>::new();
    for b in &trials {
        use arrow_array::cast::AsArray;
        let groups = b.column_by_name("group").unwrap();
        let groups = groups.as_dictionary::<arrow_array::types::Int32Type>();
        let names = groups.values().as_string::<i32>();
        for k in groups.keys().iter().flatten() {
            *per_group
                .entry(names.value(k as usize).to_string())
                .or_default() += 1;
        }
    }
    let (pbt, grid) = (per_group["pbt"], per_group["grid"]);
    assert_eq!((pbt, grid), (2 * (16 + 30), 2 * (8 * 16 + 30)));
    assert!(
        (pbt as f64) < 0.4 * grid as f64,
        "{pbt} against {grid} trials"
    );

    // In each tone, the paired difference pbt − grid of the replayed
    // trials: its interval holds zero, and it is small beside the grid's
    // own range (the best against the worst value's error).
    let compared = hfsweep(&["summarize", out, "--compare", "pbt,grid", "--format", "csv"]);
    let text = String::from_utf8(compared.stdout).unwrap();
    let mut lines = text.lines().filter(|l| l.contains(','));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let pairs: Vec<Vec<&str>> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[at("scope")] == "condition" && r[at("row")] == "pair")
        .collect();
    assert_eq!(pairs.len(), 2, "{text}");
    for r in pairs {
        let num = |name: &str| r[at(name)].parse::<f64>().unwrap();
        let (d, lo, hi) = (num("value"), num("ci_low"), num("ci_high"));
        assert!(
            lo <= 0.0 && 0.0 <= hi,
            "tone {}: pbt − grid {d} [{lo}, {hi}]",
            r[0]
        );
        assert!(d.abs() < 0.002, "tone {}: pbt − grid {d}", r[0]);
    }
}
