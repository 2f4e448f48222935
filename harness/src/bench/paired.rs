//! The figures a conclusion can rest on: each agent's SR with its standard
//! error, and the layer's lead over each baseline paired on the same
//! episodes. One episode of a 30-episode split is 3.3 points; a lead means
//! something only next to its standard error.

use super::*;

/// One agent against another on the episodes both ran, pooled over the
/// split's sets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedLead {
    pub split: String,
    pub agent: Agent,
    pub against: Agent,
    pub episodes: usize,
    /// SR and its binomial standard error, sqrt(p(1 - p) / n).
    pub sr: f64,
    pub sr_se: f64,
    pub against_sr: f64,
    pub against_se: f64,
    /// Mean of the per-episode success differences and its standard error
    /// (sample sd of the differences / sqrt(n)).
    pub lead: f64,
    pub lead_se: f64,
}

/// The aligned layer against each baseline present, per split. Episodes are
/// matched by (set, index); an episode only one of the two ran is left out.
pub fn paired_leads(episodes: &[EpisodeResult]) -> Vec<PairedLead> {
    let mut splits: Vec<&str> = episodes.iter().map(|r| r.split.as_str()).collect();
    splits.dedup();
    let mut out = vec![];
    for split in splits {
        let success = |agent: Agent| -> BTreeMap<(&str, usize), bool> {
            episodes
                .iter()
                .filter(|r| r.split == split && r.agent == agent)
                .map(|r| ((r.set.as_str(), r.index), r.metrics.success))
                .collect()
        };
        let layer = success(Agent::ContextFlow);
        if layer.is_empty() {
            continue;
        }
        for against in [Agent::ExecDriven, Agent::FullReplan] {
            let other = success(against);
            let pairs: Vec<(bool, bool)> = layer
                .iter()
                .filter_map(|(k, &a)| other.get(k).map(|&b| (a, b)))
                .collect();
            if pairs.is_empty() {
                continue;
            }
            let n = pairs.len() as f64;
            let rate = |xs: &mut dyn Iterator<Item = bool>| xs.filter(|&x| x).count() as f64 / n;
            let sr = rate(&mut pairs.iter().map(|p| p.0));
            let against_sr = rate(&mut pairs.iter().map(|p| p.1));
            let diffs: Vec<f64> = pairs
                .iter()
                .map(|&(a, b)| f64::from(u8::from(a)) - f64::from(u8::from(b)))
                .collect();
            let lead = diffs.iter().sum::<f64>() / n;
            let var = if pairs.len() > 1 {
                diffs.iter().map(|d| (d - lead).powi(2)).sum::<f64>() / (n - 1.0)
            } else {
                0.0
            };
            let binomial = |p: f64| (p * (1.0 - p) / n).sqrt();
            out.push(PairedLead {
                split: split.to_string(),
                agent: Agent::ContextFlow,
                against,
                episodes: pairs.len(),
                sr,
                sr_se: binomial(sr),
                against_sr,
                against_se: binomial(against_sr),
                lead,
                lead_se: (var / n).sqrt(),
            });
        }
    }
    out
}

/// The leads as one Markdown table.
pub fn leads_markdown(leads: &[PairedLead]) -> String {
    let mut s = String::from(
        "| Split | Episodes | contextflow SR | Baseline | Baseline SR | Lead (paired) |\n\
         |---|---:|---:|---|---:|---:|\n",
    );
    for l in leads {
        s.push_str(&format!(
            "| {} | {} | {:.1} ± {:.1}% | {} | {:.1} ± {:.1}% | {:+.1} ± {:.1} points |\n",
            l.split,
            l.episodes,
            100.0 * l.sr,
            100.0 * l.sr_se,
            l.against.name(),
            100.0 * l.against_sr,
            100.0 * l.against_se,
            100.0 * l.lead,
            100.0 * l.lead_se,
        ));
    }
    s.push_str("\n± is one standard error; the lead is paired on the same episodes.\n\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(set: &str, index: usize, agent: Agent, success: bool) -> EpisodeResult {
        EpisodeResult {
            split: "native".into(),
            set: set.into(),
            index,
            episode: format!("e{index}"),
            diagnostic: None,
            agent,
            metrics: EpisodeMetrics {
                ne: 0.0,
                success,
                end_success: success,
                oracle_success: success,
                spl: 0.0,
                progress: 0.0,
                steps: 0,
                path_length: 0.0,
                reference_length: 0.0,
                outcome: contextflow_sim::metrics::Outcome::Budget,
            },
            updates: BTreeMap::new(),
            support: Support::default(),
            trace: None,
        }
    }

    #[test]
    fn the_lead_is_paired_and_its_error_is_of_the_differences() {
        // Four episodes: the layer wins 0 and 1, both win 2, both lose 3;
        // exec-driven also ran an episode the layer did not (left out).
        let mut rs = vec![];
        for (i, (a, b)) in [(true, false), (true, false), (true, true), (false, false)]
            .into_iter()
            .enumerate()
        {
            rs.push(result("seed-1", i, Agent::ContextFlow, a));
            rs.push(result("seed-1", i, Agent::ExecDriven, b));
        }
        rs.push(result("seed-1", 9, Agent::ExecDriven, true));
        let leads = paired_leads(&rs);
        assert_eq!(leads.len(), 1, "full-replan ran nothing: no row");
        let l = &leads[0];
        assert_eq!((l.episodes, l.against), (4, Agent::ExecDriven));
        assert_eq!((l.sr, l.against_sr, l.lead), (0.75, 0.25, 0.5));
        // Differences 1, 1, 0, 0: sample sd sqrt(1/3), over sqrt(4).
        assert!((l.lead_se - (1.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
        assert!((l.sr_se - (0.75f64 * 0.25 / 4.0).sqrt()).abs() < 1e-12);
        let md = leads_markdown(&leads);
        assert!(
            md.contains(
                "| native | 4 | 75.0 ± 21.7% | exec-driven | 25.0 ± 21.7% | +50.0 ± 28.9 points |"
            ),
            "{md}"
        );
    }
}
