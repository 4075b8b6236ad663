//! Why an episode failed.

use serde::Serialize;

/// The explicit failure reasons of an episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// No pick grasp survived edge masking on the target.
    NoPickGrasp,
    /// No place grasp on the object model.
    NoPlaceGrasp,
    /// Some required pose had no IK solution.
    NoIk,
    /// RRT-Connect found no path.
    NoPath,
    /// Every required configuration collided.
    Collision,
    /// The held object slipped from the cup during execution.
    GraspLost,
    /// The released object left the table.
    LeftTable,
    /// The object ended on the shelf facing the wrong way.
    WrongFacing,
    /// The object did not end at the placement target.
    NotPlaced,
    /// The planner proposed no reorientation pose (e.g. perception found no target).
    NoCandidate,
    /// Perception found no target, or no pose for it, to plan with.
    NotPerceived,
    /// Suction was switched on with nothing within its reach (the object was not where the
    /// robot believed).
    SuctionMissed,
    /// The cup took hold of another object than the target (a grasp on a neighbour).
    WrongObject,
    /// Looking again after a release, the robot did not find the object.
    LostSight,
    /// The world could not do what the robot asked (a bad plan, no scene, no answer).
    WorldRefused,
}

impl Failure {
    /// The snake_case name used in JSON and tables (a new reason goes into [`Failure::ALL`] too).
    pub fn name(self) -> &'static str {
        match self {
            Failure::NoPickGrasp => "no_pick_grasp",
            Failure::NoPlaceGrasp => "no_place_grasp",
            Failure::NoIk => "no_ik",
            Failure::NoPath => "no_path",
            Failure::Collision => "collision",
            Failure::GraspLost => "grasp_lost",
            Failure::LeftTable => "left_table",
            Failure::WrongFacing => "wrong_facing",
            Failure::NotPlaced => "not_placed",
            Failure::NoCandidate => "no_candidate",
            Failure::NotPerceived => "not_perceived",
            Failure::SuctionMissed => "suction_missed",
            Failure::WrongObject => "wrong_object",
            Failure::LostSight => "lost_sight",
            Failure::WorldRefused => "world_refused",
        }
    }

    /// Every reason.
    pub const ALL: [Failure; 15] = [
        Failure::NoPickGrasp,
        Failure::NoPlaceGrasp,
        Failure::NoIk,
        Failure::NoPath,
        Failure::Collision,
        Failure::GraspLost,
        Failure::LeftTable,
        Failure::WrongFacing,
        Failure::NotPlaced,
        Failure::NoCandidate,
        Failure::NotPerceived,
        Failure::SuctionMissed,
        Failure::WrongObject,
        Failure::LostSight,
        Failure::WorldRefused,
    ];

    /// The reason [`Failure::name`] gives `name`.
    pub fn by_name(name: &str) -> Option<Failure> {
        Failure::ALL.into_iter().find(|f| f.name() == name)
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_failure_is_found_by_its_name_and_names_are_unique() {
        for f in Failure::ALL {
            assert_eq!(Failure::by_name(f.name()), Some(f));
            assert_eq!(Failure::ALL.iter().filter(|g| g.name() == f.name()).count(), 1, "{f}");
        }
        assert_eq!(Failure::by_name("no_such_failure"), None);
    }
}
