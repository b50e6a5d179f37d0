"""The standard error of each cell's difference from the control, the same
study run unpaired and paired (`paired = true`), at the same n.

    python3 scripts/paired-se.py results/trainers results/trainers-paired

Each cell's first n replicates and the control's first n (n = the cell's
replicates) are compared: unpaired, by Welch's SE, √(s²_cell/n + s²_control/n);
paired, by the SE of the n differences of replicate r from control
replicate r, sd(d)/√n. Diverged trials are left out (with their partners,
when paired) and counted. Prints a Markdown table and the median ratio.
"""

import sys

import duckdb


def trials(results: str):
    return duckdb.sql(
        f"""
        SELECT t.cell, t."group", t.replicate, t.final_error, t.diverged,
               t.feedback_model, t.feedback_delay, t.p_correct
        FROM '{results}/trials/*.parquet' t
        """
    ).df()


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    unpaired, paired = (trials(d) for d in sys.argv[1:])
    rows = []
    for name, t in (("unpaired", unpaired), ("paired", paired)):
        control = t[t.group == "control"].set_index("replicate")
        for (group, model, delay, pc), cell in t[t.group != "control"].groupby(
            ["group", "feedback_model", "feedback_delay", "p_correct"], observed=True
        ):
            cell = cell.set_index("replicate")
            n = len(cell)
            both = cell.merge(
                control.loc[: n - 1], left_index=True, right_index=True, suffixes=("", "_c")
            )
            ok = both[~both.diverged & ~both.diverged_c]
            a, c = ok.final_error, ok.final_error_c
            if name == "paired":
                se = (a - c).std(ddof=1) / len(ok) ** 0.5
            else:
                se = (a.var(ddof=1) / len(a) + c.var(ddof=1) / len(c)) ** 0.5
            rows.append((group, model, delay, pc, name, se, n - len(ok)))
    by = {}
    for group, model, delay, pc, name, se, lost in rows:
        by.setdefault((group, model, delay, pc), {})[name] = (se, lost)
    print("| group | rule | delay | P(correct) | SE unpaired | SE paired | paired / unpaired | pairs lost |")
    print("|---|---|---|---|---|---|---|---|")
    ratios = []
    for (group, model, delay, pc), r in by.items():
        (u, _), (p, lost) = r["unpaired"], r["paired"]
        ratios.append(p / u)
        print(f"| {group} | {model} | {delay} | {pc} | {u:.4f} | {p:.4f} | {p / u:.2f} | {lost} |")
    ratios.sort()
    print(f"\nmedian ratio {ratios[len(ratios) // 2]:.2f} (range {ratios[0]:.2f}–{ratios[-1]:.2f}) over {len(ratios)} cells")
    return 0


if __name__ == "__main__":
    sys.exit(main())
