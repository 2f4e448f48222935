//! The executor port: the only way the engine reaches a delegated executor.
//! It starts, stops and reassigns executors and reads what they report; how an
//! executor works inside (its grounding, its termination logic) stays hidden.

use super::events::Observation;
use super::trace::Annotation;
use crate::ontology::LabelId;
use serde::Serialize;

/// What an executor says of its own loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ExecStatus {
    /// Not started.
    #[default]
    Idle,
    /// Working on its goal.
    Running,
    /// Ended, saying it reached its goal.
    Succeeded,
    /// Ended, saying it could not.
    Failed,
    /// Ended, unable to move on.
    Blocked,
}

impl ExecStatus {
    /// Every status, in the schema's order.
    pub const ALL: [ExecStatus; 5] = [
        ExecStatus::Idle,
        ExecStatus::Running,
        ExecStatus::Succeeded,
        ExecStatus::Failed,
        ExecStatus::Blocked,
    ];

    /// The status named `name` (`running`), as [`ExecStatus::name`] gives it.
    pub fn parse(name: &str) -> Option<ExecStatus> {
        ExecStatus::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Variant names as declared by `enum ExecutorStatus` in the schema.
    pub fn name(self) -> &'static str {
        match self {
            ExecStatus::Idle => "idle",
            ExecStatus::Running => "running",
            ExecStatus::Succeeded => "succeeded",
            ExecStatus::Failed => "failed",
            ExecStatus::Blocked => "blocked",
        }
    }

    /// The executor has ended its own loop.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            ExecStatus::Succeeded | ExecStatus::Failed | ExecStatus::Blocked
        )
    }
}

/// What an executor reports about itself each step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct ExecutorReport {
    /// Its own status.
    pub status: ExecStatus,
    /// Its own progress estimate on the delegated subtask, 0..1.
    pub progress: f64,
    /// Its own confidence, 0..1.
    pub confidence: f64,
    /// It is running a recovery behaviour (backing off, re-planning locally).
    pub recovering: bool,
}

/// What a stage asks of its carrier: the action and target, never the rules.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageGoal {
    /// Index of the stage in the workflow.
    pub stage: usize,
    /// The stage's goal, as the instruction worded it.
    pub goal: String,
    /// The stage's action (`exit`, `search`, ...), if any.
    pub action: Option<String>,
    /// The landmark, object or room the stage is about.
    pub target: Option<LabelId>,
}

/// Implemented by whatever hosts the executors (the simulator harness, a
/// robot bridge). Executors are identified by their index in the schema's
/// `executors { ... }` declaration.
pub trait ExecutorPort {
    /// Start `executor` on `goal`.
    fn start(&mut self, executor: u32, goal: &StageGoal);
    /// Stop the current executor.
    fn stop(&mut self);
    /// Hand the same stage to another executor. Default: stop, then start.
    fn reassign(&mut self, executor: u32, goal: &StageGoal) {
        self.stop();
        self.start(executor, goal);
    }
    /// Run the current executor on the same goal again from where it is
    /// (its stage goes on after it ended).
    fn restart(&mut self);
    /// What the current executor reports now.
    fn report(&self) -> ExecutorReport;
    /// The executor currently assigned, if any.
    fn current(&self) -> Option<u32>;
}

/// What a session drives when it owns the loop ([`super::session::Session::run`]):
/// the executors behind the port, acting for a body that perceives.
pub trait Embodied: ExecutorPort {
    /// Perceives where the body is now, in the engine's terms.
    fn observe(&mut self) -> Observation;
    /// What viewers should see with this step's decision (the pose).
    fn annotation(&self) -> Annotation {
        Annotation::default()
    }
    /// The current executor acts once on the last perception; `false` when
    /// it has ended (nothing moved).
    fn act(&mut self) -> bool;
    /// Spends a step in place.
    fn idle(&mut self);
    /// STOP.
    fn halt(&mut self);
}

/// A session can drive a port it borrows: the caller keeps the body and
/// world behind it once the session is done.
impl<P: ExecutorPort + ?Sized> ExecutorPort for &mut P {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        (**self).start(executor, goal)
    }
    fn stop(&mut self) {
        (**self).stop()
    }
    fn reassign(&mut self, executor: u32, goal: &StageGoal) {
        (**self).reassign(executor, goal)
    }
    fn restart(&mut self) {
        (**self).restart()
    }
    fn report(&self) -> ExecutorReport {
        (**self).report()
    }
    fn current(&self) -> Option<u32> {
        (**self).current()
    }
}

impl<P: Embodied + ?Sized> Embodied for &mut P {
    fn observe(&mut self) -> Observation {
        (**self).observe()
    }
    fn annotation(&self) -> Annotation {
        (**self).annotation()
    }
    fn act(&mut self) -> bool {
        (**self).act()
    }
    fn idle(&mut self) {
        (**self).idle()
    }
    fn halt(&mut self) {
        (**self).halt()
    }
}

/// A port that hosts no executors and records the calls made to it: for
/// replaying hand-made evidence, where no executor exists.
#[derive(Debug, Clone, Default)]
pub struct LoggingPort {
    /// Every call made, in order.
    pub calls: Vec<String>,
    /// The executor last started or reassigned.
    pub current: Option<u32>,
    /// What `report` returns.
    pub report: ExecutorReport,
}

impl ExecutorPort for LoggingPort {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.current = Some(executor);
        self.calls.push(format!(
            "start executor#{executor} on stage #{}",
            goal.stage
        ));
    }
    fn stop(&mut self) {
        self.calls.push("stop".into());
        self.current = None;
    }
    fn reassign(&mut self, executor: u32, goal: &StageGoal) {
        self.calls.push(format!(
            "reassign stage #{} to executor#{executor}",
            goal.stage
        ));
        self.current = Some(executor);
    }
    fn restart(&mut self) {
        self.calls.push("restart".into());
    }
    fn report(&self) -> ExecutorReport {
        self.report
    }
    fn current(&self) -> Option<u32> {
        self.current
    }
}
