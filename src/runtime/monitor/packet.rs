//! Assembling one evidence packet from the monitor's state: every field the
//! schema's bindings name, and the memory cues for the active stage.

use super::Monitor;
use crate::lang::{AnchorEntry, Evidence, Val};
use crate::ontology::LabelId;
use crate::runtime::events::Packet;
use crate::runtime::memory::MemoryCue;
use crate::runtime::port::ExecStatus;

impl Monitor {
    pub(super) fn packet(&self) -> Packet {
        let b = &self.bindings;
        let step = self.step;
        let mut ev = Evidence::empty(self.width);
        let slots = &mut ev.slots;
        slots[b.observation] = Val::Text(self.summary.clone());
        let a = &b.anchors;
        slots[a.slot] = Val::Map(
            self.memory
                .short
                .anchors
                .iter()
                .map(|t| {
                    let in_view = t.last_seen == step;
                    let mut fields = crate::lang::eval::absent(a.width);
                    fields[a.visible] = Val::Bool(in_view);
                    fields[a.distance] = Val::Num(t.distance);
                    fields[a.bearing] = Val::Num(t.bearing);
                    fields[a.confidence] = Val::Num(t.confidence);
                    fields[a.held] = Val::Num(if in_view { t.streak as f64 } else { 0.0 });
                    AnchorEntry {
                        label: t.label,
                        fields,
                    }
                })
                .collect(),
        );
        slots[b.progress] = Val::Num(self.report.progress.clamp(0.0, 1.0));
        slots[b.stalled_steps] = Val::Num(self.stalled as f64);
        let [none, recovering, blocked] = b.recovery.variants;
        slots[b.recovery.slot] = Val::Sym(if self.report.status == ExecStatus::Blocked {
            blocked
        } else if self.report.recovering {
            recovering
        } else {
            none
        });
        let active = self.plan.active;
        let later: Vec<LabelId> = match active {
            Some(k) => self
                .plan
                .stage_labels
                .iter()
                .skip(k + 1)
                .flatten()
                .copied()
                .collect(),
            None => vec![],
        };
        let mut disc: Vec<LabelId> = self
            .memory
            .short
            .anchors
            .iter()
            .filter(|a| a.confidence >= self.cfg.discovery_confidence && later.contains(&a.label))
            .map(|a| a.label)
            .collect();
        disc.sort_unstable();
        disc.dedup();
        slots[b.discoveries] = Val::Set(disc);
        slots[b.uncertainty] = Val::Num(self.uncertainty());
        let contradiction =
            active.is_some() && self.memory.short.failures >= self.cfg.contradiction_failures;
        slots[b.contradiction] = Val::Bool(contradiction);
        slots[b.contradicted] = Val::Set(match (contradiction, self.plan.target) {
            (true, Some(t)) => vec![t],
            _ => vec![],
        });
        slots[b.fitness] = Val::Num(self.fitness());
        if let Some(e) = self.executor {
            slots[b.executor_kind] = Val::Sym(e);
        }
        slots[b.executor_status.slot] =
            Val::Sym(b.executor_status.variants[self.report.status as usize]);
        slots[b.executor_confidence] = Val::Num(self.report.confidence.clamp(0.0, 1.0));
        slots[b.executor_steps] = Val::Num(self.exec_steps as f64);
        if let Some(r) = self.region {
            slots[b.region] = Val::Sym(r);
        }
        slots[b.region_held] = Val::Num(self.region_streak as f64);
        slots[b.region_changed] = Val::Bool(
            self.region.is_some()
                && self.stage_region.is_some()
                && self.region != self.stage_region,
        );
        if let Some(v) = self.places.current() {
            slots[b.place] = Val::Sym(v.kind);
            slots[b.place_held] = Val::Num(step.saturating_sub(v.entered) as f64);
        }
        slots[b.place_visits] = Val::Num(self.places.entered() as f64);
        slots[b.place_revisited] = Val::Bool(self.places.revisited());
        slots[b.place_through_door] =
            Val::Bool(self.places.current().is_some_and(|v| v.through_door));
        if let Some(m) = self.travelled {
            slots[b.travelled] = Val::Num(m);
        }
        slots[b.place_changed] =
            Val::Bool(self.stage_place.is_some() && self.places.index() != self.stage_place);
        let mut remembered: Vec<LabelId> = self
            .memory
            .long
            .discovered
            .iter()
            .map(|d| d.label)
            .collect();
        remembered.sort_unstable();
        slots[b.remembered] = Val::Set(remembered);
        slots[b.prefix_valid] = Val::Bool(
            active.is_none_or(|k| self.memory.repairs_at(k) < self.cfg.max_suffix_repairs),
        );
        slots[b.stage_failures] = Val::Num(self.memory.short.failures as f64);
        slots[b.stage_transfers] = Val::Num(self.stage_transfers as f64);
        slots[b.stage_steps] = Val::Num(step.saturating_sub(self.memory.short.since_step) as f64);
        Packet {
            step,
            evidence: ev,
            cues: self.cues(),
        }
    }

    /// Memory retrieved for the active stage and the labels it needs.
    pub(super) fn cues(&self) -> Vec<MemoryCue> {
        let Some(k) = self.plan.active else {
            return vec![];
        };
        let names = |l: LabelId| self.label_name(l);
        let mut out = self.memory.by_stage(k);
        if let Some(labels) = self.plan.stage_labels.get(k) {
            for l in labels {
                out.extend(self.memory.by_label(*l, &names));
            }
        }
        out
    }
}
