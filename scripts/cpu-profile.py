"""Where a trial-step's time goes on the fast CPU backend: reads a `perf
record` of `hfsweep run` and the binary's debug information, and prints the
share of samples in each phase of `Lazy::step_as` (src/backend/lazy.rs) as
a Markdown table. A sample is placed by its inline chain (addr2line -i): the
function just inside `step_as` names its phase, and inside the transition
the section of MODEL.md it computes. Usage: cpu-profile.py PERF_DATA BINARY."""

import collections
import re
import subprocess
import sys

PHASES = {
    "policy": "catch-up: s_t's records brought up to date, μ, σ, V(s_t)",
    "td_error": "V(s_{t+1}) for the TD error: s_{t+1}'s records read",
    "update_active": "update: s_t's records written",
    "update_idle": "ring: the last K steps' sums",
    "settle": "settle: step t − K's records (tile coder aside)",
    "after": "the rule's own state",
    "act": "the rule's own state",
}
TRANSITION = {
    "advance": "§2 EMG samples (Philox, Box–Muller, the moving average)",
    "action": "§4.2 the policy's sample (Philox, Box–Muller)",
    "feedback": "§5 the trainer (feedback, delivery, attention)",
    "receive": "§5 the trainer (feedback, delivery, attention)",
    "attend": "§5 the trainer (feedback, delivery, attention)",
    "before": "§5 the trainer (feedback, delivery, attention)",
    "shaping": "§5 the trainer (feedback, delivery, attention)",
}
OTHER_TRANSITION = "§1, §3 the arm, the target, the projection"
TILES = "§3 the tile coder (s_{t+1}'s and step t − K's features)"


def samples(data):
    """Counts of sampled addresses, by DSO, as (dso, address) → count."""
    out = subprocess.run(
        ["perf", "script", "-i", data, "-F", "ip,dso"], capture_output=True, text=True, check=True
    ).stdout
    counts = collections.Counter()
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 2:
            counts[(parts[1].strip("()"), int(parts[0], 16))] += 1
    return counts


def file_address(data, binary):
    """Maps a sampled address of `binary` to its address in the file's
    debug information (the executable is position-independent)."""
    events = subprocess.run(
        ["perf", "script", "-i", data, "--show-mmap-events"], capture_output=True, text=True
    ).stdout
    m = re.search(
        r"\[0x([0-9a-f]+)\(0x[0-9a-f]+\) @ 0x([0-9a-f]+) .*r-xp " + re.escape(binary), events
    )
    base, offset = int(m.group(1), 16), int(m.group(2), 16)
    load = next(
        line.split()
        for line in subprocess.run(["readelf", "-lW", binary], capture_output=True, text=True).stdout.splitlines()
        if "LOAD" in line and "R E" in line
    )
    shift = int(load[2], 16) - int(load[1], 16)
    return lambda ip: ip - base + offset + shift


def chains(binary, addresses):
    """Each address's inline chain, innermost first, as short names."""
    out = subprocess.run(
        ["addr2line", "-e", binary, "-i", "-f", "-C", "-a"] + ["%x" % a for a in addresses],
        capture_output=True, text=True, check=True,
    ).stdout.splitlines()
    result, current, i = {}, None, 0
    while i < len(out):
        if out[i].startswith("0x"):
            current = int(out[i], 16)
            result[current] = []
            i += 1
        else:
            name = re.sub(r"<.*", "", out[i]).split("::")[-1]
            result[current].append(name)
            i += 2
    return result


def phase(chain):
    if "active_features" in chain:
        return TILES
    if "step_as" not in chain:
        for name, label in [("record", "§2 calibration run (before step 0)"),
                            ("Recorder", "curves: the recorder's bins"),
                            ("weights_finite", "end of a trial: weights checked, outcome"),
                            ("end", "end of a trial: weights checked, outcome")]:
            if name in chain:
                return label
        return "outside a step: output, set-up"
    i = chain.index("step_as")
    inner = chain[i - 1] if i > 0 else "step_as"
    if inner == "transition":
        j = i - 1
        section = chain[j - 1] if j > 0 else "transition"
        return TRANSITION.get(section, OTHER_TRANSITION)
    return PHASES.get(inner, "the step's own bookkeeping (ring slot, swaps, loops)")


def main(data, binary):
    counts = samples(data)
    total = sum(counts.values())
    to_file = file_address(data, binary)
    ours = {ip: to_file(ip) for (dso, ip) in counts if dso == binary}
    inline = chains(binary, sorted(set(ours.values())))
    shares = collections.Counter()
    for (dso, ip), n in counts.items():
        if dso == binary:
            shares[phase(inline.get(ours[ip], []))] += n
        elif "libm" in dso:
            shares["libm: exp for σ, sin for the target"] += n
        else:
            shares["other libraries and the kernel"] += n
    print(f"| phase ({total} samples) | share |")
    print("|---|---|")
    for label, n in shares.most_common():
        print(f"| {label} | {100 * n / total:.1f} % |")


if __name__ == "__main__":
    main(*sys.argv[1:])
