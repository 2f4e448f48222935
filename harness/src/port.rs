//! The simulator's executors behind the engine's executor port, and
//! perception in the engine's terms.

use contextflow::lang::ExecutorRole;
use contextflow::runtime::{Detection as EngineDetection, Observation as EngineObservation};
use contextflow::runtime::{ExecStatus, ExecutorPort, ExecutorReport, StageGoal};
use contextflow::Engine;
use contextflow_sim::agent::{Action, Pose};
use contextflow_sim::executors::{make, Executor, Goal, Report, Status, AVOID_RADIUS_M};
use contextflow_sim::perception::{Detection, Observation};
use contextflow_sim::role::Role;
use contextflow_sim::scene::ClassTable;
use contextflow_sim::world::{Grid, P2};

/// The simulator's executors behind the engine's port.
pub struct SimPort {
    names: Vec<String>,
    execs: Vec<Box<dyn Executor>>,
    classes: ClassTable,
    labels: Vec<String>,
    current: Option<u32>,
    goal: Option<Goal>,
    /// A start waits for the next action, which knows the agent's pose.
    pending: bool,
    /// Landmark instances excluded for the rest of the episode.
    avoid: Vec<P2>,
}

impl SimPort {
    /// One executor per executor the schema declares, built for its role.
    pub fn new(engine: &Engine, classes: &ClassTable) -> Result<SimPort, String> {
        let names: Vec<String> = engine
            .schema
            .executors
            .iter()
            .map(|e| e.name.clone())
            .collect();
        let execs = sim_roles(engine)?.into_iter().map(make).collect();
        Ok(SimPort {
            names,
            execs,
            classes: classes.clone(),
            labels: engine
                .ontology
                .classes
                .iter()
                .map(|c| c.name.clone())
                .collect(),
            current: None,
            goal: None,
            pending: false,
            avoid: vec![],
        })
    }

    fn sim_goal(&self, g: &StageGoal) -> Goal {
        let target = g.target.and_then(|l| self.labels.get(l as usize).cloned());
        Goal {
            avoid: self.avoid.clone(),
            ..Goal::new(
                g.action.as_deref().unwrap_or("go_to"),
                target,
                &g.goal,
                &self.classes,
            )
        }
    }

    /// Excludes the instance the current executor committed to from every
    /// goal started from now on.
    pub fn exclude_committed(&mut self) {
        let committed = self
            .current
            .and_then(|k| self.execs[k as usize].committed());
        if let Some(p) = committed {
            if !self.avoid.iter().any(|a| (*a - p).norm() < AVOID_RADIUS_M) {
                self.avoid.push(p);
            }
        }
    }

    /// The current executor's next action; `None` once it has terminated.
    pub fn act(&mut self, obs: &Observation, pose: &Pose, map: &Grid) -> Option<Action> {
        let k = self.current? as usize;
        if self.pending {
            self.pending = false;
            let g = self.goal.clone()?;
            self.execs[k].start(g, pose);
        }
        self.execs[k].act(obs, pose, map)
    }

    pub fn executor_name(&self) -> Option<&str> {
        self.current
            .and_then(|c| self.names.get(c as usize))
            .map(String::as_str)
    }
}

impl ExecutorPort for SimPort {
    fn restart(&mut self) {
        if self.current.is_some() && self.goal.is_some() {
            self.pending = true;
        }
    }
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.current = Some(executor);
        self.goal = Some(self.sim_goal(goal));
        self.pending = true;
    }

    fn stop(&mut self) {
        self.current = None;
        self.goal = None;
    }

    fn report(&self) -> ExecutorReport {
        engine_report(
            self.current.map(|k| self.execs[k as usize].report()),
            self.pending,
        )
    }

    fn current(&self) -> Option<u32> {
        self.current
    }
}

/// A simulator executor's report in the engine's terms: `None` when no
/// executor is assigned; a start that waits for the next action reports
/// running, with no progress yet.
pub fn engine_report(r: Option<Report>, pending: bool) -> ExecutorReport {
    let Some(r) = r else {
        return ExecutorReport::default();
    };
    if pending {
        return ExecutorReport {
            status: ExecStatus::Running,
            progress: 0.0,
            confidence: 0.5,
            recovering: false,
        };
    }
    ExecutorReport {
        status: match r.status {
            Status::Idle => ExecStatus::Idle,
            Status::Running => ExecStatus::Running,
            Status::Succeeded => ExecStatus::Succeeded,
            Status::Failed => ExecStatus::Failed,
            Status::Blocked => ExecStatus::Blocked,
        },
        progress: r.progress as f64,
        confidence: r.confidence as f64,
        recovering: r.recovering,
    }
}

/// Perception output in the engine's terms (classes the ontology lacks are dropped).
pub fn to_engine(obs: &Observation, engine: &Engine) -> EngineObservation {
    detections_to_engine(&obs.detections, obs.region.as_deref(), engine)
}

/// Detections and a region estimate, named as the simulator names them, in
/// the engine's terms: the one mapping both worlds' perception goes through.
pub fn detections_to_engine(
    detections: &[Detection],
    region: Option<&str>,
    engine: &Engine,
) -> EngineObservation {
    EngineObservation {
        detections: detections
            .iter()
            .filter_map(|d| {
                engine
                    .ontology
                    .lookup(&d.class)
                    .map(|label| EngineDetection {
                        label,
                        distance: d.distance as f64,
                        bearing: d.bearing as f64,
                        confidence: d.confidence as f64,
                    })
            })
            .collect(),
        region: region.and_then(|r| engine.ontology.lookup(r)),
        // The body's own belief of where it is is added by its host.
        position: None,
        summary: String::new(),
    }
}

/// The simulator's role for each executor the schema declares, in order:
/// both worlds build their executors from this one list.
pub fn sim_roles(engine: &Engine) -> Result<Vec<Role>, String> {
    engine
        .schema
        .executors
        .iter()
        .map(|e| match e.role {
            Some(ExecutorRole::Route) => Ok(Role::Route),
            Some(ExecutorRole::Search) => Ok(Role::Search),
            Some(ExecutorRole::Approach) => Ok(Role::Approach),
            None => Err(format!(
                "executor `{}` declares no role, and the simulator builds executors by role: write `{}: route` (or `search`, `approach`) in the schema's `executors` block",
                e.name, e.name
            )),
        })
        .collect()
}
