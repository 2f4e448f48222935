//! The monitor's settings: time scales, thresholds and the weights of its
//! estimates, every number it uses in one place.

use super::{Doorway, MemoryConfig};
use serde::Serialize;

/// Every setting of the monitor; `Default` is the houses' time scale, and
/// each world's profile adjusts what differs (the graph's steps are moves).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MonitorConfig {
    /// Packets reach the planner this many steps after their events.
    pub latency: u32,
    /// Confidence moves this fraction towards a fresh detection.
    pub confidence_gain: f64,
    /// Per-step multiplicative decay of an unseen anchor's confidence.
    pub confidence_decay: f64,
    /// Anchors below this confidence are forgotten.
    pub drop_below: f64,
    /// A claimed success needs the target within this many metres.
    pub success_radius: f64,
    /// Steps of progress history used for fitness.
    pub fitness_window: usize,
    /// Stalled steps at which fitness falls to 1/e of the executor's confidence.
    pub stall_scale: f64,
    /// Steps after an executor starts before its fitness is judged.
    pub fitness_warmup: u32,
    /// Failures at the active stage that make a contradiction.
    pub contradiction_failures: u32,
    /// An executor that reports running without progress this long has failed
    /// in all but name (a stuck planner never says so itself).
    pub stall_failure_steps: u32,
    /// Suffix repairs at one stage after which the prefix is suspect.
    pub max_suffix_repairs: usize,
    /// A door or room seen this close becomes a key spatial node.
    pub key_node_radius: f64,
    /// A tracked anchor this confident is a discovery (and remembered).
    pub discovery_confidence: f64,
    /// Progress must rise by more than this to count as progress.
    pub progress_epsilon: f64,
    /// Steps after the target was first seen before a weak track of it
    /// counts as uncertainty (before, it is still building confidence).
    pub settle_steps: u32,
    /// How fitness weighs the executor's self-confidence `c`:
    /// `base + (1 - base) * c`, before stalls and oscillation discount it.
    pub fitness_confidence_base: f64,
    /// Fitness multipliers while the executor is blocked / recovering.
    pub blocked_fitness: f64,
    /// See `blocked_fitness`.
    pub recovering_fitness: f64,
    /// The fitness a just-started executor is given at least (warm-up).
    pub warmup_fitness: f64,
    /// Ambiguity when several instances of the target are in view.
    pub several_instances_ambiguity: f64,
    /// Ambiguity when a look-alike class is in view alongside the target
    /// with at least `lookalike_ratio` of its confidence.
    pub lookalike_ambiguity: f64,
    /// See `lookalike_ambiguity`.
    pub lookalike_ratio: f64,
    /// Net region readings of another room kind that move the place
    /// ([`super::place::PlaceTracker`]); 1 follows every reading.
    pub place_margin: u32,
    /// Metres from where the agent stood in an earlier place of a kind that
    /// make the current place of that kind a revisit (needs the host's
    /// position, [`crate::runtime::events::Observation::position`]).
    pub place_radius: f64,
    /// Metres within which a rejected success claim repeated by the
    /// executor counts as made from the same spot: the second one is a
    /// stage failure (an executor that cannot do better there).
    pub claim_spot_m: f64,
    /// How a door passage is judged: a new place where two rooms of one
    /// kind meet ([`super::place::PlaceTracker::pass_door`]).
    pub doorway: Doorway,
    /// How much the memory keeps and retrieves.
    pub memory: MemoryConfig,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            latency: 1,
            confidence_gain: 0.5,
            confidence_decay: 0.9,
            drop_below: 0.05,
            success_radius: 2.0,
            fitness_window: 20,
            stall_scale: 30.0,
            fitness_warmup: 10,
            contradiction_failures: 2,
            stall_failure_steps: 60,
            max_suffix_repairs: 2,
            key_node_radius: 1.5,
            discovery_confidence: 0.3,
            progress_epsilon: 0.005,
            settle_steps: 5,
            fitness_confidence_base: 0.4,
            blocked_fitness: 0.2,
            recovering_fitness: 0.6,
            warmup_fitness: 0.7,
            several_instances_ambiguity: 0.5,
            lookalike_ambiguity: 0.6,
            lookalike_ratio: 0.5,
            place_margin: 3,
            place_radius: 0.5,
            claim_spot_m: 0.5,
            doorway: Doorway::default(),
            memory: MemoryConfig::default(),
        }
    }
}
