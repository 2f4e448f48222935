//! The executor port of a remote client: the engine's calls on it are kept
//! for the reply (the client carries them out), and its report is what the
//! client last said.

use contextflow::runtime::Session;
use contextflow::runtime::{ExecStatus, ExecutorPort, ExecutorReport, StageGoal};
use serde_json::{json, Value};

/// A call the engine made on the executor port, for the client to carry out.
pub(super) enum PortCall {
    Start(u32, StageGoal),
    Reassign(u32, StageGoal),
    Stop,
    Restart,
}

/// The executor port of a remote client: it keeps the calls for the reply
/// and reports what the client last said.
#[derive(Default)]
pub struct RemotePort {
    calls: Vec<PortCall>,
    current: Option<u32>,
    pub(super) report: ExecutorReport,
}

impl RemotePort {
    /// A newly assigned executor is running, as far as the engine knows,
    /// until the client reports otherwise.
    fn assigned(&mut self, executor: u32) {
        self.current = Some(executor);
        self.report = ExecutorReport {
            status: ExecStatus::Running,
            confidence: 1.0,
            ..ExecutorReport::default()
        };
    }
}

impl ExecutorPort for RemotePort {
    fn start(&mut self, executor: u32, goal: &StageGoal) {
        self.assigned(executor);
        self.calls.push(PortCall::Start(executor, goal.clone()));
    }
    fn stop(&mut self) {
        self.current = None;
        self.calls.push(PortCall::Stop);
    }
    fn reassign(&mut self, executor: u32, goal: &StageGoal) {
        self.assigned(executor);
        self.calls.push(PortCall::Reassign(executor, goal.clone()));
    }
    fn restart(&mut self) {
        self.calls.push(PortCall::Restart);
    }
    fn report(&self) -> ExecutorReport {
        self.report
    }
    fn current(&self) -> Option<u32> {
        self.current
    }
}

/// The port calls made since the last reply, named for the client.
pub(super) fn port_calls(session: &mut Session<'_, RemotePort>) -> Value {
    let calls = std::mem::take(&mut session.port.calls);
    let engine = session.engine();
    let wf = &session.planner.workflow;
    let goal = |call: &str, e: u32, g: &StageGoal| {
        json!({
            "call": call,
            "executor": engine.executor_name(e),
            "stage": wf.stages.get(g.stage).map(|s| s.id.as_str()),
            "goal": g.goal,
            "action": g.action,
            "target": g.target.map(|t| engine.ontology.name(t)),
        })
    };
    Value::Array(
        calls
            .iter()
            .map(|c| match c {
                PortCall::Start(e, g) => goal("start", *e, g),
                PortCall::Reassign(e, g) => goal("reassign", *e, g),
                PortCall::Stop => json!({"call": "stop"}),
                PortCall::Restart => json!({"call": "restart"}),
            })
            .collect(),
    )
}
