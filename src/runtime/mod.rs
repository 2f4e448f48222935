//! The alignment runtime: what runs between a planner and its executors, for
//! a simulator and for a real robot stack alike.
//!
//! * [`events`] — the vocabulary: observations, detections, stage events, plan view, packets
//! * [`port`] — how the engine drives an executor it does not see inside
//! * [`memory`] — short-term (active stage) and long-term (task) memory
//! * [`belief`] — the stage belief: which stage is in progress, and whether the active one is done
//! * [`monitor`] — turns observations and executor status into evidence packets,
//!   on its own thread ([`monitor::AsyncMonitor`]) with latency counted in steps
//! * [`planner`] — holds the workflow and applies scoped updates as plan diffs
//! * [`trace`] — the versioned, line-by-line decision trace and its reader
//! * [`trace_writer`] — writes it from the engine's own values, each field only when it changed
//! * [`live`] — the engine in force, swapped between two decisions on a reload
//! * [`session`] — one episode: monitor → decision → planner → port → trace
//! * [`replay`] — re-decides a recorded trace with edited rules
//! * [`watch`] — hot reload: re-checks edited rule and contract files and swaps the table

pub mod belief;
pub mod events;
pub mod fixture;
pub mod live;
pub mod memory;
pub mod monitor;
pub mod planner;
pub mod port;
pub mod replay;
pub mod session;
pub mod trace;
pub mod trace_writer;
pub mod view;
pub mod watch;
