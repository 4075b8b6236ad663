//! Which world the robot acts in: the realistic one, which differs from what the robot assumes
//! (its camera's noise and calibration, its objects' physics), or the ideal one, the robot's
//! exact twin, kept as a named comparison.

use std::fmt;
use std::str::FromStr;

/// The world's kind, named in every table, settings file and recording.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Realism {
    /// A noisy depth camera whose pose is off by a little, and physics the robot does not know,
    /// drawn from the episode's seed.
    #[default]
    Realistic,
    /// The robot's twin: an exact camera where it is assumed to be, the catalogue's physics.
    Ideal,
}

impl Realism {
    /// Every kind, in the order tables list them.
    pub const ALL: [Realism; 2] = [Realism::Realistic, Realism::Ideal];

    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Realism::Realistic => "realistic",
            Realism::Ideal => "ideal",
        }
    }
}

impl Realism {
    /// The world a file's metadata names (`world`); files made before the world could differ
    /// from the robot's twin name none and were of the ideal one.
    pub fn of_metadata(world: Option<&str>) -> Result<Realism, String> {
        world.map_or(Ok(Realism::Ideal), str::parse)
    }
}

impl fmt::Display for Realism {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Realism {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Realism::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| format!("unknown world {s:?}; expected realistic or ideal"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_an_unknown_one_is_named() {
        for r in Realism::ALL {
            assert_eq!(r.name().parse::<Realism>(), Ok(r));
            assert_eq!(serde_json::to_string(&r).unwrap(), format!("\"{r}\""));
        }
        assert_eq!(Realism::default(), Realism::Realistic);
        assert!("real".parse::<Realism>().unwrap_err().contains("\"real\""));
        assert_eq!(Realism::of_metadata(None), Ok(Realism::Ideal));
        assert_eq!(Realism::of_metadata(Some("realistic")), Ok(Realism::Realistic));
        assert!(Realism::of_metadata(Some("twin")).is_err());
    }
}
