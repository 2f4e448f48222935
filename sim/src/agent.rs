//! The agent: R2R-CE's action space (forward 0.25 m, turn 15°, stop) on a
//! disk body that collides with walls.

use crate::world::{World, P2, V2};
use nalgebra::{Isometry2, Vector2};
use serde::Serialize;

pub const STEP_M: f32 = 0.25;
pub const TURN_DEG: f32 = 15.0;
pub const DEFAULT_BUDGET: u32 = 500;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    Forward,
    TurnLeft,
    TurnRight,
    Stop,
}

/// Position and heading (radians, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    pub x: f32,
    pub y: f32,
    pub heading: f32,
}

impl Pose {
    pub fn new(x: f32, y: f32, heading_deg: f32) -> Pose {
        Pose {
            x,
            y,
            heading: heading_deg.to_radians(),
        }
    }

    pub fn position(&self) -> P2 {
        P2::new(self.x, self.y)
    }

    pub fn iso(&self) -> Isometry2<f32> {
        Isometry2::new(Vector2::new(self.x, self.y), self.heading)
    }

    pub fn forward(&self) -> V2 {
        V2::new(self.heading.cos(), self.heading.sin())
    }

    /// Bearing of a world point in degrees, positive to the left, in (-180, 180].
    pub fn bearing_to(&self, p: P2) -> f32 {
        let local = self.iso().inverse_transform_point(&p);
        local.y.atan2(local.x).to_degrees()
    }

    /// The world point at `distance` metres and `bearing` degrees.
    pub fn project(&self, distance: f32, bearing_deg: f32) -> P2 {
        self.iso().transform_point(&P2::new(
            distance * bearing_deg.to_radians().cos(),
            distance * bearing_deg.to_radians().sin(),
        ))
    }
}

/// The agent's state in one episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Agent {
    pub pose: Pose,
    pub steps: u32,
    pub stopped: bool,
    pub collided: bool,
    pub path: Vec<(f32, f32)>,
}

impl Agent {
    pub fn new(pose: Pose) -> Agent {
        Agent {
            pose,
            steps: 0,
            stopped: false,
            collided: false,
            path: vec![(pose.x, pose.y)],
        }
    }

    /// Applies one action; a forward step into a wall leaves the agent in place.
    pub fn act(&mut self, world: &World, a: Action) {
        if self.stopped {
            return;
        }
        self.steps += 1;
        self.collided = false;
        match a {
            Action::Forward => {
                let here = self.pose.position();
                let step = self.pose.forward() * STEP_M;
                // As in Habitat, a blocked step slides along the wall: the
                // larger axis component of the motion is tried on its own.
                let (sx, sy) = (V2::new(step.x, 0.0), V2::new(0.0, step.y));
                let slides = if step.x.abs() >= step.y.abs() {
                    [step, sx, sy]
                } else {
                    [step, sy, sx]
                };
                let free = |d: V2| {
                    let next = here + d;
                    // Check the midpoint too, so a thin wall is never stepped through.
                    d.norm() > 0.05
                        && !world.collides(next)
                        && !world.collides(here + d / 2.0)
                        && world.line_of_sight(here, next)
                };
                match slides.iter().position(|d| free(*d)) {
                    Some(k) => {
                        let next = here + slides[k];
                        self.pose.x = next.x;
                        self.pose.y = next.y;
                        self.collided = k > 0;
                    }
                    None => self.collided = true,
                }
            }
            Action::TurnLeft => self.pose.heading = wrap(self.pose.heading + TURN_DEG.to_radians()),
            Action::TurnRight => {
                self.pose.heading = wrap(self.pose.heading - TURN_DEG.to_radians())
            }
            Action::Stop => self.stopped = true,
        }
        self.path.push((self.pose.x, self.pose.y));
    }
}

pub fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let mut x = a % t;
    if x > std::f32::consts::PI {
        x -= t;
    } else if x <= -std::f32::consts::PI {
        x += t;
    }
    x
}
