// The rules' own state (src/model/rules/mod.rs): per trial,
// `config.rule_stride` floats of its share of the `floats` buffer
// (layout.wgsl), which the module that includes this declares: the rule's head, then a slot of its width
// per feature. The constants and the dispatch `rule_<hook>` come from the
// rules' table.

fn rule_value(trial: u32, j: u32) -> f32 {
    return floats[own_at(trial) + j];
}

fn set_rule_value(trial: u32, j: u32, x: f32) {
    floats[own_at(trial) + j] = x;
}

// Feature i's slot, zeros beyond the rule's width.
fn rule_slot(p: TrialParams, trial: u32, i: u32) -> vec2<f32> {
    let width = rule_width(p.rule);
    let at = rule_head(p.rule) + width * i;
    var slot = vec2<f32>(0.0);
    if (width > 0u) {
        slot.x = rule_value(trial, at);
    }
    if (width > 1u) {
        slot.y = rule_value(trial, at + 1u);
    }
    return slot;
}

fn set_rule_slot(p: TrialParams, trial: u32, i: u32, slot: vec2<f32>) {
    let width = rule_width(p.rule);
    let at = rule_head(p.rule) + width * i;
    if (width > 0u) {
        set_rule_value(trial, at, slot.x);
    }
    if (width > 1u) {
        set_rule_value(trial, at + 1u, slot.y);
    }
}

// What a rule that reads s_t (`Rule::READS`) reads of feature i.
fn rule_read(p: TrialParams, trial: u32, i: u32) -> f32 {
    return rule_value(trial, rule_head(p.rule) + rule_width(p.rule) * i);
}
