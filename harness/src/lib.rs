//! The one place the engine and the simulator meet. The engine drives
//! executors through [`contextflow::runtime::ExecutorPort`];
//! [`port::SimPort`] implements it over the simulator's executors.
//! [`episode::run_episode`] runs one episode for an [`agents::Agent`];
//! [`bench`](mod@bench) runs splits of episodes in parallel and aggregates the paper's
//! tables.
//!
//! Neither side knows anything of episode types or what an episode is
//! "meant" to show: agents see the instruction, the executors' reports and
//! perception, nothing else. The diagnostic type of a stress episode is read
//! only by [`bench`](mod@bench)'s aggregation.

// Diagnostics travel on the cold path only (as in the engine).
#![allow(clippy::result_large_err)]

pub mod agents;
pub mod align;
pub mod annotation;
pub mod audit;
pub mod bench;
pub mod embodiment;
pub mod episode;
pub mod fault_study;
pub mod faults;
pub mod graph;
pub mod port;
pub mod r2r;
pub mod repairs;
pub mod scenes;
pub mod splits;
pub mod trace_meta;

pub use agents::{Agent, Engines};
pub use episode::{
    run_episode, sink_demo_spec, workflow_for, EpisodeOutcome, EpisodeSpec, Recording,
};
pub use port::{to_engine, SimPort};
