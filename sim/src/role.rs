//! The parts an executor plays, which both worlds build one executor for.
//!
//! The simulator does not name executors: a host's schema does (the engine's
//! `executors { name: role }` block), and the harness asks a world for the
//! executor of each declared role.

/// What an executor is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Route-scale navigation towards a door, room or landmark.
    Route,
    /// Room-scale search for an object class.
    Search,
    /// The precise final approach to a visible target.
    Approach,
}

impl Role {
    /// Every role a world builds an executor for.
    pub const ALL: [Role; 3] = [Role::Route, Role::Search, Role::Approach];
}
