//! The executor port: the only way the engine reaches a delegated executor.
//! It starts, stops and reassigns executors and reads what they report; how an
//! executor works inside (its grounding, its termination logic) stays hidden.

// The port's report types are the runtime's shared vocabulary (events.rs);
// they are named here too because every host implementing a port uses them.
use super::events::{Annotation, Observation};
pub use super::events::{ExecStatus, ExecutorReport};
use crate::ontology::LabelId;
use serde::Serialize;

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
    /// The stage's bytes of the instruction, when it has them: a host that
    /// reads the instruction itself (the fault study) places the stage by it.
    pub span: Option<(usize, usize)>,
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
