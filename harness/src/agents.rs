//! The agents compared in the benchmark. All get the same instruction, the
//! same offline-instantiated stages, the same executors and the same budget;
//! they differ only in how the task state is kept.

use contextflow::diag::Diagnostic;
use contextflow::project::Project;
use contextflow::rules::Ablation;
use contextflow::Engine;
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Agent {
    /// The full alignment layer.
    #[serde(rename = "contextflow")]
    ContextFlow,
    /// Hands off on executor termination, fixed executor per stage, retries a
    /// failed stage (the role BUMBLE plays in the paper).
    ExecDriven,
    /// Replans the task from the instruction on any failure and resumes where
    /// it is: the stages it completed stay done, the executors that failed
    /// are tried last (MoMa-LLM's role). It checks no evidence either.
    FullReplan,
    /// The alignment layer without evidence-based promotion.
    NoPromote,
    /// The alignment layer without executor transfer.
    NoTransfer,
    /// The alignment layer without refinement.
    NoRefine,
    /// The alignment layer repairing globally instead of the suffix only.
    GlobalRepair,
    /// Reference of the fault study: the alignment layer told the truth of
    /// every follower's report and of every follower still walking. It takes
    /// a true claim at its word, never takes a faulty one, and never hands a
    /// stage on while a follower without a fault still walks; everything else
    /// is the layer's. What a perfect monitor gains with the layer's updates.
    OracleMonitor,
    /// Reference on the navigation graph: a random walk of R2R's mean path
    /// length, then STOP (R2R's own lower reference).
    Random,
    /// Reference on the navigation graph: the shortest path to the goal,
    /// then STOP (the ceiling; it is told the goal).
    Oracle,
}

impl Agent {
    pub const ALL: [Agent; 7] = [
        Agent::ContextFlow,
        Agent::ExecDriven,
        Agent::FullReplan,
        Agent::NoPromote,
        Agent::NoTransfer,
        Agent::NoRefine,
        Agent::GlobalRepair,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Agent::ContextFlow => "contextflow",
            Agent::ExecDriven => "exec-driven",
            Agent::FullReplan => "full-replan",
            Agent::NoPromote => "no-promote",
            Agent::NoTransfer => "no-transfer",
            Agent::NoRefine => "no-refine",
            Agent::GlobalRepair => "global-repair",
            Agent::OracleMonitor => "oracle-monitor",
            Agent::Random => "random",
            Agent::Oracle => "oracle",
        }
    }

    /// The two reference agents of the navigation-graph benchmark.
    pub const REFERENCE: [Agent; 2] = [Agent::Random, Agent::Oracle];

    /// The fault study's reference agent (it needs the study's truth).
    pub const STUDY_REFERENCE: [Agent; 1] = [Agent::OracleMonitor];

    pub fn parse(s: &str) -> Result<Agent, String> {
        Agent::ALL
            .iter()
            .chain(&Agent::REFERENCE)
            .chain(&Agent::STUDY_REFERENCE)
            .copied()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Agent::ALL
                    .iter()
                    .chain(&Agent::REFERENCE)
                    .chain(&Agent::STUDY_REFERENCE)
                    .map(|a| a.name())
                    .collect();
                format!("unknown agent `{s}`; expected one of {}", names.join(", "))
            })
    }

    /// A comma-separated list, `all` (the seven agents of the house
    /// benchmark), or the groups `baselines`, `ablations`, `reference`.
    pub fn parse_list(s: &str) -> Result<Vec<Agent>, String> {
        let mut out = vec![];
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            match part {
                "all" => out.extend(Agent::ALL),
                "baselines" => out.extend([Agent::ExecDriven, Agent::FullReplan]),
                "ablations" => out.extend(&Agent::ALL[3..]),
                "reference" => out.extend(Agent::REFERENCE),
                p => out.push(Agent::parse(p)?),
            }
        }
        out.sort();
        out.dedup();
        if out.is_empty() {
            return Err("no agents given".into());
        }
        Ok(out)
    }

    pub fn ablation(self) -> Option<Ablation> {
        match self {
            Agent::NoPromote => Some(Ablation::NoPromote),
            Agent::NoTransfer => Some(Ablation::NoTransfer),
            Agent::NoRefine => Some(Ablation::NoRefine),
            Agent::GlobalRepair => Some(Ablation::GlobalRepair),
            _ => None,
        }
    }

    /// Whether the agent runs the alignment layer (and so writes a decision trace).
    pub fn aligned(self) -> bool {
        !matches!(
            self,
            Agent::ExecDriven | Agent::FullReplan | Agent::Random | Agent::Oracle
        )
    }

    /// A reference agent: no contracts, no executors (random walk, oracle).
    pub fn reference(self) -> bool {
        Agent::REFERENCE.contains(&self)
    }
}

/// One compiled engine per agent: the project's rules, ablated where asked.
pub struct Engines {
    engines: Vec<(Agent, Engine)>,
}

impl Engines {
    pub fn load(
        project: &Project,
        rules: Option<&Path>,
        agents: &[Agent],
    ) -> Result<Engines, Vec<Diagnostic>> {
        let mut engines = vec![];
        for &a in agents {
            let mut rs = project.rules(rules)?;
            if let Some(ab) = a.ablation() {
                ab.apply(&mut rs);
            }
            let e = Engine::new(project.schema()?, project.ontology()?, &rs)?;
            engines.push((a, e));
        }
        Ok(Engines { engines })
    }

    pub fn get(&self, a: Agent) -> &Engine {
        &self
            .engines
            .iter()
            .find(|(b, _)| *b == a)
            .expect("engine loaded for every agent asked for")
            .1
    }
}
