//! Sweep files: expansion, ids and seeds, and the messages for bad input.

use hfsweep::model::params::{self, Value};
use hfsweep::model::rng::trial_seed;
use hfsweep::sweep::Sweep;
use std::path::Path;

fn parse(text: &str) -> Sweep {
    Sweep::parse(text, "test.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn error(text: &str) -> String {
    Sweep::parse(text, "bad.toml")
        .expect_err("should be refused")
        .to_string()
}

fn value(sweep: &Sweep, cell: usize, key: &str) -> Value {
    sweep.cells[cell].values[params::spec(key).unwrap().0].clone()
}

#[test]
fn the_paper_sweep_expands_to_28_cells_and_249_trials() {
    let s = Sweep::load(Path::new("sweeps/paper.toml")).unwrap();
    assert_eq!(s.cells.len(), 28);
    assert_eq!(s.trials.len(), 27 * 7 + 60);
    assert_eq!(s.steps, 10_000);
    assert_eq!(s.bin_steps, 100);
    let ids: std::collections::HashSet<u64> = s.trials.iter().map(|t| t.trial_id).collect();
    assert_eq!(ids.len(), s.trials.len());
    for t in &s.trials {
        assert_eq!(t.seed, trial_seed(2017, t.trial_id));
    }
    let control = &s.cells[27];
    assert_eq!(s.groups[control.group].name, "control");
    assert_eq!(s.trials.iter().filter(|t| t.cell == 27).count(), 60);
    // Replicates count 0.. within each cell.
    assert_eq!(
        s.trials
            .iter()
            .filter(|t| t.cell == 3)
            .map(|t| t.replicate)
            .collect::<Vec<_>>(),
        (0..7).collect::<Vec<_>>()
    );
    // Defaults fill what the file does not set.
    assert_eq!(value(&s, 0, "gamma"), Value::Real(0.9));
    assert_eq!(
        value(&s, 0, "tile_resolutions"),
        Value::IntList(vec![5, 8, 12, 20])
    );
}

#[test]
fn cells_do_not_depend_on_the_order_keys_are_written_in() {
    let a =
        parse("name='a'\nseed=1\nsteps=10\n[[group]]\np_feedback=[0.1,0.2]\nsmear=[0.3,0.5,0.7]\n");
    let b =
        parse("name='a'\nseed=1\nsteps=10\n[[group]]\nsmear=[0.3,0.5,0.7]\np_feedback=[0.1,0.2]\n");
    assert_eq!(a.cells.len(), 6);
    for (x, y) in a.cells.iter().zip(&b.cells) {
        assert_eq!(x.values, y.values);
    }
    assert_eq!(a.trials, b.trials);
    // The first key in sorted order varies slowest.
    assert_eq!(value(&a, 0, "p_feedback"), Value::Real(0.1));
    assert_eq!(value(&a, 1, "smear"), Value::Real(0.5));
    assert_eq!(value(&a, 3, "p_feedback"), Value::Real(0.2));
}

#[test]
fn a_trials_seed_depends_on_its_id_alone() {
    let small = parse("name='a'\nseed=5\nsteps=10\n[[group]]\nreplicates=3\np_feedback=[0.1]\n");
    let large = parse("name='a'\nseed=5\nsteps=10\n[[group]]\nreplicates=3\np_feedback=[0.1,0.2]\n[[group]]\nreplicates=9\n");
    assert_eq!(small.trials[..], large.trials[..3]);
    let other = parse("name='a'\nseed=6\nsteps=10\n[[group]]\nreplicates=3\np_feedback=[0.1]\n");
    assert_ne!(small.trials[0].seed, other.trials[0].seed);
}

#[test]
fn a_trial_is_what_it_is_not_where_it_is() {
    let a =
        parse("name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\nreplicates=2\nsmear=[0.2,0.5]\n");
    // A value inserted before, a group before, a base value that is the
    // default: the trials of `a` keep their ids and seeds.
    let b = parse("name='a'\nseed=5\nsteps=10\n[base]\ngamma=0.9\n[[group]]\nname='h'\n[[group]]\nname='g'\nreplicates=3\nsmear=[0.1,0.2,0.5]\n");
    let theirs = b.by_id();
    for t in &a.trials {
        let u = theirs[&t.trial_id];
        assert_eq!(u.seed, t.seed);
        assert_eq!(u.replicate, t.replicate);
        assert_eq!(
            b.cells[u.cell as usize].values,
            a.cells[t.cell as usize].values
        );
    }
    let all = |s: &Sweep| s.trials.iter().map(|t| t.trial_id).collect();
    assert!(a.check_grows_into(&b, &all(&a)).is_ok());
    assert!(b.check_grows_into(&a, &all(&b)).is_err());
    // Trials not yet written may go.
    assert!(b.check_grows_into(&a, &all(&a)).is_ok());
    // A random group's sample keeps its values when more are drawn.
    let r = |n: u32| {
        parse(&format!("name='a'\nseed=5\nsteps=10\n[[group]]\nname='r'\nmethod='random'\nsamples={n}\nsmear={{dist='uniform',low=0.0,high=1.0}}\n"))
    };
    let (few, many) = (r(3), r(5));
    assert_eq!(
        few.cells[..].iter().map(|c| &c.values).collect::<Vec<_>>(),
        many.cells[..3]
            .iter()
            .map(|c| &c.values)
            .collect::<Vec<_>>()
    );
    assert_eq!(few.trials[..], many.trials[..3]);
    // A range is the list it spells, extended or not, and −0 is 0.
    let list = parse("name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\nsmear=[0.1,0.3,0.5]\n");
    let range = parse(
        "name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\nsmear={start=0.1,stop=0.5,num=3}\n",
    );
    let longer = parse(
        "name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\nsmear={start=0.1,stop=0.7,num=4}\n",
    );
    assert_eq!(list.trials, range.trials);
    assert!(range.check_grows_into(&longer, &all(&range)).is_ok());
    let zero = |z: &str| {
        parse(&format!(
            "name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\ntheta_lo={z}\n"
        ))
        .trials
    };
    assert_eq!(zero("-0.0"), zero("0.0"));
    assert!(
        error("name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\ntheta_lo=[0.0,-0.0]\n")
            .contains("0 is listed twice")
    );
    // The same point twice in one group is refused, at the value listed twice.
    assert!(
        error("name='a'\nseed=5\nsteps=10\n[[group]]\nname='g'\nsmear=[0.2,0.2]\n")
            .contains("key `smear`: 0.2 is listed twice")
    );
}

#[test]
fn ranges_are_inclusive_and_evenly_spaced() {
    let s = parse("name='a'\nseed=1\nsteps=10\n[[group]]\nsmear={start=0.0,stop=0.9,num=4}\n");
    let smears: Vec<Value> = (0..4).map(|c| value(&s, c, "smear")).collect();
    assert_eq!(smears, [0.0, 0.3, 0.6, 0.9].map(Value::Real).to_vec());
    let dense = Sweep::load(Path::new("sweeps/dense.toml")).unwrap();
    assert!(dense.trials.len() >= 32_768);
}

#[test]
fn paired_replicates_share_a_seed_and_keep_their_ids() {
    let text = "name='a'\nseed=5\nsteps=10\npaired=true\n[[group]]\nname='g'\nreplicates=3\np_correct=[0.6,0.9]\n\
                [[group]]\nname='c'\nreplicates=4\np_feedback=0.0\n[[group]]\nname='apart'\npaired=false\nreplicates=2\n";
    let s = parse(text);
    let seed = |cell: u32, r: u32| {
        s.trials
            .iter()
            .find(|t| t.cell == cell && t.replicate == r)
            .unwrap()
            .seed
    };
    for r in 0..3 {
        assert_eq!(seed(0, r), seed(1, r));
        assert_eq!(seed(0, r), seed(2, r), "the paired control too");
    }
    assert_ne!(seed(0, 0), seed(0, 1));
    assert_ne!(seed(3, 0), seed(0, 0), "a group can opt out");
    let ids: std::collections::HashSet<u64> = s.trials.iter().map(|t| t.trial_id).collect();
    assert_eq!(ids.len(), s.trials.len(), "ids stay distinct");
    // Without `paired`, the same trials have the seeds of their ids.
    let unpaired = parse(&text.replace("paired=true\n", ""));
    for (p, u) in s.trials.iter().zip(&unpaired.trials) {
        assert_eq!(p.trial_id, u.trial_id);
        assert_eq!(u.seed, trial_seed(5, u.trial_id));
    }
    let e = error("name='a'\nseed=1\nsteps=10\npaired='yes'\n[[group]]\n");
    assert!(
        e.contains("bad.toml:4:") && e.contains("`paired`") && e.contains("true, false"),
        "{e}"
    );
    let e = error("name='a'\nseed=1\nsteps=10\n[[group]]\nname='g'\npaired=1\n");
    assert!(e.contains("group `g`, key `paired`"), "{e}");
}

#[test]
fn a_log_range_is_spaced_by_equal_ratios() {
    let s = parse(
        "name='a'\nseed=1\nsteps=10\n[[group]]\nalpha_mu={start=0.001,stop=0.1,num=3,log=true}\n",
    );
    let alphas: Vec<Value> = (0..3).map(|c| value(&s, c, "alpha_mu")).collect();
    // 0.01 as a list would write it, not exp(ln 0.01)'s 0.010000000000000002.
    assert_eq!(alphas, [0.001, 0.01, 0.1].map(Value::Real).to_vec());
    let e =
        error("name='a'\nseed=1\nsteps=10\n[[group]]\nsmear={start=0.0,stop=0.9,num=4,log=true}\n");
    assert!(
        e.contains("bad.toml:5:") && e.contains("smear") && e.contains("above 0"),
        "{e}"
    );
    let e =
        error("name='a'\nseed=1\nsteps=10\n[[group]]\nsmear={start=0.1,stop=0.9,num=4,log=1}\n");
    assert!(e.contains("`log` = 1") && e.contains("true, false"), "{e}");
}

#[test]
fn random_groups_are_drawn_from_the_seed_within_bounds() {
    let text = "name='r'\nseed=3\nsteps=10\n[[group]]\nmethod='random'\nsamples=50\nreplicates=2\n\
                p_feedback={dist='loguniform',low=0.001,high=0.2}\nsmear={dist='uniform',low=0.0,high=1.0}\nemg_lead={dist='uniform',low=0,high=4}\np_correct=0.8\n";
    let a = parse(text);
    let b = parse(text);
    assert_eq!(a.cells.len(), 50);
    assert_eq!(a.trials.len(), 100);
    for (x, y) in a.cells.iter().zip(&b.cells) {
        assert_eq!(x.values, y.values);
        let p = x.params.p_feedback;
        assert!((0.001..=0.2).contains(&p), "{p}");
        assert!((0.0..1.0).contains(&x.params.smear));
        assert!(x.params.emg_lead <= 4);
        assert_eq!(x.params.p_correct, 0.8);
    }
    let distinct: std::collections::BTreeSet<u32> =
        a.cells.iter().map(|c| c.params.emg_lead).collect();
    assert!(distinct.len() > 2);
}

#[test]
fn base_values_apply_to_every_group() {
    let s = parse("name='a'\nseed=1\nsteps=10\n[base]\ngamma=0.5\ntile_resolutions=[4,6]\n[[group]]\n[[group]]\ngamma=[0.7]\n");
    assert_eq!(s.cells[0].params.gamma, 0.5);
    assert_eq!(s.cells[0].params.tile_resolutions, vec![4, 6]);
    assert_eq!(s.cells[1].params.gamma, 0.7);
}

#[test]
fn list_parameters_can_be_swept() {
    let s = parse("name='a'\nseed=1\nsteps=10\n[[group]]\ntile_resolutions=[[4],[5,8]]\n");
    assert_eq!(s.cells.len(), 2);
    assert_eq!(s.cells[1].params.tile_resolutions, vec![5, 8]);
}

#[test]
fn bad_input_names_the_file_line_key_and_range() {
    let head = "name='a'\nseed=1\nsteps=10\n[[group]]\n";
    let e = error(&format!("{head}p_feedbak=[0.1]\n"));
    assert!(e.starts_with("bad.toml:5:"), "{e}");
    assert!(
        e.contains("`p_feedbak`") && e.contains("did you mean `p_feedback`"),
        "{e}"
    );
    let e = error(&format!("{head}p_correct=[0.5,1.5]\n"));
    assert!(
        e.contains("bad.toml:5:")
            && e.contains("p_correct")
            && e.contains("1.5")
            && e.contains("[0, 1]"),
        "{e}"
    );
    let e = error(&format!("{head}smear=1.0\n"));
    assert!(e.contains("smear") && e.contains("[0, 1)"), "{e}");
    let e = error("name='a'\nseed=1\nsteps=0\n[[group]]\n");
    assert!(
        e.contains("bad.toml:3:") && e.contains("steps") && e.contains("[1, "),
        "{e}"
    );
    let e = error(&format!("{head}smear={{start=0.5,stop=0.1,num=3}}\n"));
    assert!(e.contains("stop") && e.contains("start"), "{e}");
    let e = error(&format!("{head}smear={{start=0.1,stop=0.5,num=0}}\n"));
    assert!(e.contains("num = 0"), "{e}");
    let e = error(&format!("{head}replicates=0\n"));
    assert!(e.contains("replicates") && e.contains("[1, "), "{e}");
    let e = error(&format!("{head}p_feedback=[]\n"));
    assert!(e.contains("empty"), "{e}");
    let e = error(&format!("{head}theta_lo=2.0\n"));
    assert!(e.contains("theta_hi") && e.contains("above"), "{e}");
    let e = error("name='a'\nseed=1\nsteps=10\n");
    assert!(e.contains("no [[group]]"), "{e}");
    let e = error("name='a'\nseed=1\nstpes=10\n[[group]]\n");
    assert!(e.contains("stpes") && e.contains("line 3"), "{e}");
    let e = error(&format!("{head}emg_lead=1.5\n"));
    assert!(e.contains("emg_lead") && e.contains("whole number"), "{e}");
    let e = error(&format!(
        "{head}method='random'\nsamples=3\nsmear={{dist='uniform',low=0.5,high=1.5}}\n"
    ));
    assert!(e.contains("smear") && e.contains("[0, 1)"), "{e}");
    let e = error("name='a b'\nseed=1\nsteps=10\n[[group]]\n");
    assert!(e.contains("`name`"), "{e}");
    let e = error("name='a'\nseed=1\nsteps=10\n[[group]]\nname='x'\n[[group]]\nname='x'\n");
    assert!(e.contains("unique"), "{e}");
    let e = error("name = 'a'\nseed = 1\nsteps = [");
    assert!(e.starts_with("bad.toml: TOML parse error at line 3"), "{e}");
}

#[test]
fn a_file_is_valid_or_not_the_same_on_every_machine() {
    // Too large to expand on most machines, and invalid in its last cell:
    // the bound it breaks is reported, not this machine's memory.
    let e = error(
        "name='a'\nseed=1\nsteps=10\n[[group]]\nreplicates=2000000000\ntheta_lo=[0.0, 2.0]\ntheta_hi=1.5\n",
    );
    assert!(e.contains("theta_hi") && e.contains("must be above"), "{e}");
    assert!(!e.contains("to expand"), "{e}");
}

#[test]
fn a_grid_is_walked_with_its_last_key_fastest() {
    let s = parse(
        "name='a'\nseed=1\nsteps=10\n[[group]]\np_correct=[0.6,0.9]\np_feedback=[0.1,0.2,0.3]\n",
    );
    let points: Vec<(f32, f32)> = s
        .cells
        .iter()
        .map(|c| (c.params.p_correct, c.params.p_feedback))
        .collect();
    assert_eq!(
        points,
        [
            (0.6, 0.1),
            (0.6, 0.2),
            (0.6, 0.3),
            (0.9, 0.1),
            (0.9, 0.2),
            (0.9, 0.3)
        ]
    );
}

#[test]
fn a_crossed_random_group_runs_every_sample_at_every_grid_point() {
    let plain = "name='x'\nseed=4\nsteps=10\n[[group]]\nname='s'\nmethod='random'\nsamples=3\nreplicates=2\n\
                 feedback_scale={dist='loguniform',low=0.3,high=30.0}\n";
    let crossed = format!("{plain}[group.cross]\np_feedback=[0.0, 0.05]\nsmear=[0.2, 0.5, 0.9]\n");
    let (a, b) = (parse(plain), parse(&crossed));
    assert_eq!(b.cells.len(), 3 * 2 * 3);
    assert_eq!(b.trials.len(), 3 * 6 * 2);
    assert_eq!(b.groups[0].cross, ["p_feedback", "smear"]);
    for c in &b.cells {
        let s = c.sample.expect("a random group's cell has a sample") as usize;
        // A sample's draws are the same at every point, and those of the
        // group without the cross.
        assert_eq!(
            value(&b, c.id as usize, "feedback_scale"),
            value(&a, s, "feedback_scale")
        );
    }
    let points: std::collections::BTreeSet<(u32, String, String)> = b
        .cells
        .iter()
        .map(|c| {
            let at = |k| format!("{:?}", value(&b, c.id as usize, k));
            (c.sample.unwrap(), at("p_feedback"), at("smear"))
        })
        .collect();
    assert_eq!(points.len(), 18, "each sample at each point once");
    // Without a cross, a sample is one cell, with the ids it always had.
    assert!(a
        .cells
        .iter()
        .enumerate()
        .all(|(i, c)| c.sample == Some(i as u32)));
    let a_ids: Vec<u64> = a.trials.iter().map(|t| t.trial_id).collect();
    let again: Vec<u64> = parse(&plain.replace("samples=3", "samples=4"))
        .trials
        .iter()
        .map(|t| t.trial_id)
        .take(6)
        .collect();
    assert_eq!(a_ids, again, "more samples keep the trials");
    let grown = parse(&crossed.replace("[0.0, 0.05]", "[0.0, 0.05, 0.09]"));
    let ids: std::collections::HashSet<u64> = grown.trials.iter().map(|t| t.trial_id).collect();
    assert!(
        b.trials.iter().all(|t| ids.contains(&t.trial_id)),
        "a grid point added keeps every trial"
    );
    assert_eq!(b.optional_columns(), ["sample"]);
    assert!(a.optional_columns().is_empty());
    // A directory written without the cross is not grown into one: its
    // trials table has no `sample`.
    let written: std::collections::HashSet<u64> = a.trials.iter().map(|t| t.trial_id).collect();
    let e = a
        .check_grows_into(
            &parse(&format!("{plain}[group.cross]\np_feedback=0.0\n")),
            &written,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("`sample`") && e.contains("another --out"), "{e}");
}
