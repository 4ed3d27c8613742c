//! `dynamocap evaluate`'s JSON and the events of its runs.

use serde_json::{json, Value};

use super::{rmsd_json, Events};
use crate::bounds::entry_checks;
use crate::evaluate::Entry;
use crate::reference_numbers::References;

/// `dynamocap evaluate`'s JSON document; with `bounds`, each run's checks against them.
pub fn entries_json(entries: &[Entry], bounds: Option<&References>) -> Value {
    let trials: Vec<Value> = entries
        .iter()
        .map(|e| {
            let mut v = json!({
                "model": e.model,
                "trial": e.trial,
                "measurements": e.measurements.name(),
                "registration": if e.calibrated { "calibrated" } else { "given" },
                "rmsd": rmsd_json(&e.rmsd.whole),
                "rmsd_after_1s": rmsd_json(&e.rmsd.after_1s),
                "gravity_tilt_deg": e.gravity_tilt_deg,
                "events": e.events.map(|ev| ev.json(None)),
                "error": e.error,
            });
            if let Some(refs) = bounds {
                let checks: Vec<Value> = entry_checks(e, refs)
                    .into_iter()
                    .map(|(window, c)| {
                        json!({"window": window, "name": c.name, "value": c.value,
                               "bound": c.bound, "met": c.met, "text": c.text})
                    })
                    .collect();
                v["checks"] = Value::Array(checks);
            }
            v
        })
        .collect();
    json!({ "trials": trials })
}

/// One line per evaluated run whose filter reported events beyond skipped blocks (what
/// `evaluate`'s Markdown adds under its table); empty when there are none.
pub fn entries_events_text(entries: &[Entry]) -> String {
    let mut s = String::new();
    for e in entries {
        let Some(ev) = e.events else { continue };
        let quiet = Events {
            skipped_blocks: 0,
            ..ev
        } == Events::default();
        if !quiet {
            s.push_str(&format!(
                "- {} trial {} {} ({}): {}\n",
                e.model,
                e.trial,
                e.measurements.name(),
                if e.calibrated { "calibrated" } else { "given" },
                ev.words()
            ));
        }
    }
    s
}
