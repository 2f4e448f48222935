//! Results → the paper's figures: one row per agent and set, and the spread
//! (mean ± sd) over the sets of a split.

use super::*;

/// One agent's figures on one set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AgentRow {
    pub agent: Agent,
    pub summary: Summary,
    /// Handoffs judged against the truth, over the set.
    pub support: Support,
    /// Within-type SR, stress sets only.
    pub within_type: BTreeMap<String, f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetTable {
    pub split: String,
    pub set: String,
    pub rows: Vec<AgentRow>,
}

/// Mean and sample standard deviation of one figure over sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub sd: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpreadRow {
    pub agent: Agent,
    pub sets: usize,
    pub episodes: usize,
    pub figures: BTreeMap<String, Spread>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitSpread {
    pub split: String,
    pub rows: Vec<SpreadRow>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub format: &'static str,
    pub agents: Vec<Agent>,
    pub runs: usize,
    pub tables: Vec<SetTable>,
    /// Over the sets of each split, when there is more than one.
    pub spread: Vec<SplitSpread>,
    /// The layer's SR against each baseline's, paired on the same episodes.
    pub leads: Vec<super::PairedLead>,
    pub episodes: Vec<EpisodeResult>,
}

pub fn split_order(s: &str) -> u8 {
    match s {
        "native" => 0,
        "stress" => 1,
        _ => 2,
    }
}

/// Sorts results into the canonical order and refuses contradicting duplicates.
pub fn canonical(mut results: Vec<EpisodeResult>) -> Result<Vec<EpisodeResult>, String> {
    results.sort_by(|a, b| {
        (split_order(&a.split), &a.split, &a.set, a.index, a.agent).cmp(&(
            split_order(&b.split),
            &b.split,
            &b.set,
            b.index,
            b.agent,
        ))
    });
    let mut out: Vec<EpisodeResult> = Vec::with_capacity(results.len());
    for r in results {
        if let Some(last) = out.last() {
            let same = last.split == r.split
                && last.set == r.set
                && last.index == r.index
                && last.agent == r.agent;
            if same {
                if *last != r {
                    return Err(format!(
                        "two different results for {} {} {} {}: were the shards run with different inputs?",
                        r.split, r.set, r.episode, r.agent.name()
                    ));
                }
                continue;
            }
        }
        out.push(r);
    }
    Ok(out)
}

fn figures(
    s: &Summary,
    support: &Support,
    within: &BTreeMap<String, f64>,
) -> BTreeMap<String, f64> {
    let mut f = BTreeMap::from([
        ("unsupported_handoff".to_string(), support.rate()),
        ("unsupported_stop".to_string(), support.stop_rate()),
        ("sr".to_string(), s.sr),
        ("osr".to_string(), s.osr),
        ("spl".to_string(), s.spl),
        ("ne".to_string(), s.ne),
        ("progress".to_string(), s.progress),
        ("steps".to_string(), s.steps),
        ("wrong_stop".to_string(), s.wrong_stop),
        ("early_stop".to_string(), s.early_stop),
        ("budget".to_string(), s.budget),
        ("end_sr".to_string(), s.end_sr),
    ]);
    for (k, v) in within {
        f.insert(format!("sr_{k}"), *v);
    }
    f
}

/// Tables per set, spread over sets per split.
pub fn aggregate(results: Vec<EpisodeResult>) -> Result<Report, String> {
    let episodes = canonical(results)?;
    let mut agents: Vec<Agent> = episodes.iter().map(|r| r.agent).collect();
    agents.sort();
    agents.dedup();
    let mut keys: Vec<(String, String)> = episodes
        .iter()
        .map(|r| (r.split.clone(), r.set.clone()))
        .collect();
    keys.dedup();
    let mut tables = vec![];
    for (split, set) in keys {
        let mut rows = vec![];
        for &agent in &agents {
            let of: Vec<&EpisodeResult> = episodes
                .iter()
                .filter(|r| r.split == split && r.set == set && r.agent == agent)
                .collect();
            if of.is_empty() {
                continue;
            }
            let ms: Vec<EpisodeMetrics> = of.iter().map(|r| r.metrics).collect();
            let mut within = BTreeMap::new();
            for (t, _) in DIAGNOSTIC_TYPES {
                let typed: Vec<&&EpisodeResult> = of
                    .iter()
                    .filter(|r| r.diagnostic.as_deref() == Some(t))
                    .collect();
                if !typed.is_empty() {
                    let sr = typed.iter().filter(|r| r.metrics.success).count() as f64
                        / typed.len() as f64;
                    within.insert(t.to_string(), sr);
                }
            }
            let mut support = Support::default();
            for r in &of {
                support.add(&r.support);
            }
            rows.push(AgentRow {
                agent,
                summary: summarise(&ms),
                support,
                within_type: within,
            });
        }
        tables.push(SetTable { split, set, rows });
    }
    let mut spread = vec![];
    let mut splits: Vec<String> = tables.iter().map(|t| t.split.clone()).collect();
    splits.dedup();
    for split in splits {
        let of: Vec<&SetTable> = tables.iter().filter(|t| t.split == split).collect();
        if of.len() < 2 {
            continue;
        }
        let mut rows = vec![];
        for &agent in &agents {
            let per_set: Vec<(BTreeMap<String, f64>, usize)> = of
                .iter()
                .filter_map(|t| t.rows.iter().find(|r| r.agent == agent))
                .map(|r| {
                    (
                        figures(&r.summary, &r.support, &r.within_type),
                        r.summary.episodes,
                    )
                })
                .collect();
            if per_set.is_empty() {
                continue;
            }
            let mut figs = BTreeMap::new();
            for name in per_set[0].0.keys() {
                let xs: Vec<f64> = per_set
                    .iter()
                    .filter_map(|(f, _)| f.get(name).copied())
                    .collect();
                let n = xs.len() as f64;
                let mean = xs.iter().sum::<f64>() / n;
                let sd = if xs.len() > 1 {
                    (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
                } else {
                    0.0
                };
                figs.insert(name.clone(), Spread { mean, sd });
            }
            rows.push(SpreadRow {
                agent,
                sets: per_set.len(),
                episodes: per_set.iter().map(|(_, n)| n).sum(),
                figures: figs,
            });
        }
        spread.push(SplitSpread { split, rows });
    }
    Ok(Report {
        format: "contextflow-bench/1",
        agents,
        runs: episodes.len(),
        tables,
        spread,
        leads: super::paired_leads(&episodes),
        episodes,
    })
}
