//! A chaos soak's parts: a seeded schedule of faults over a launched graph's processes, and the
//! account of what the launcher then said, held against what a run must guarantee.
//!
//! The soak (`reorient soak`) runs `reorient launch` as a child and, while it runs, injects the
//! [`Schedule`]'s faults into the processes the launcher reports started: SIGKILL, or SIGSTOP
//! and SIGCONT after a pause. [`Account`] reads the launcher's lines ([`Line::parse`]) and
//! [`Account::problems`] lists every guarantee the run broke: an episode reported twice, or
//! not at all; a recording that lacks what was published; shared memory left behind.
//!
//! ```
//! use launch::chaos::{Account, Fault, Schedule};
//!
//! let mut schedule = Schedule::new(7, &["world", "executor"], &["world", "executor", "recorder"]);
//! let first = schedule.next_action();
//! assert_eq!(first, Schedule::new(7, &["world", "executor"], &["world", "executor", "recorder"]).next_action());
//! assert!(matches!(first.fault, Fault::Kill | Fault::Pause { .. }));
//!
//! let mut account = Account::default();
//! for line in [
//!     "episode   1  scene 200000 task 0 seed 0  success, direct  planning 191 ms",
//!     "episode   2  scene 200000 task 1  FAILED  interrupted: world died and was restarted",
//!     "recording: every published message is in it (20 in all)",
//!     "shared memory: nothing of run r1 left behind",
//! ] {
//!     account.read(line);
//! }
//! assert!(account.problems(2).is_empty());
//! assert_eq!(account.published, Some(20));
//! ```

use std::collections::BTreeMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A fault injected into one process.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// SIGKILL.
    Kill,
    /// SIGSTOP, then SIGCONT after `ms`.
    Pause { ms: u64 },
}

/// One scheduled fault: wait `after_ms`, then inject `fault` into `target`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Action {
    pub after_ms: u64,
    pub target: String,
    pub fault: Fault,
}

/// Time between faults, ms: long enough that most episodes of a run (about a second each)
/// meet at most one.
pub const GAP_MS: (u64, u64) = (1_500, 4_000);
/// How long a pause lasts, ms: from a blink to past the half-second a stage takes.
pub const PAUSE_MS: (u64, u64) = (200, 2_000);

/// A seeded, endless schedule of faults: each after a gap drawn from [`GAP_MS`], half of them
/// SIGKILLs of a process drawn from `kill`, half pauses (drawn from [`PAUSE_MS`]) of one
/// drawn from `pause`. The same seed gives the same schedule; which episode a fault meets
/// depends on the machine's timing.
pub struct Schedule {
    rng: ChaCha8Rng,
    kill: Vec<String>,
    pause: Vec<String>,
}

impl Schedule {
    pub fn new(seed: u64, kill: &[&str], pause: &[&str]) -> Schedule {
        let names = |list: &[&str]| list.iter().map(|s| s.to_string()).collect();
        Schedule { rng: ChaCha8Rng::seed_from_u64(seed), kill: names(kill), pause: names(pause) }
    }

    /// The next fault. With an empty list for a kind, the other kind is drawn.
    pub fn next_action(&mut self) -> Action {
        let after_ms = self.rng.random_range(GAP_MS.0..=GAP_MS.1);
        let kill = !self.kill.is_empty() && (self.pause.is_empty() || self.rng.random_bool(0.5));
        let (list, fault) = if kill {
            (&self.kill, Fault::Kill)
        } else {
            (&self.pause, Fault::Pause { ms: self.rng.random_range(PAUSE_MS.0..=PAUSE_MS.1) })
        };
        let target =
            if list.is_empty() { String::new() } else { list[self.rng.random_range(0..list.len())].clone() };
        Action { after_ms, target, fault }
    }
}

/// A line of the launcher's output that the soak reads.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line {
    /// `launch: NAME started (pid PID)`, also after each restart.
    Started { name: String, pid: i32 },
    /// `episode N ...`: one episode's account, the line after its number: an outcome
    /// (`success`, `failed (...)`) or `FAILED  interrupted: ...` ([`Account::kind`]).
    Episode { episode: u64, account: String },
    /// `recording: every published message is in it (N in all)`.
    RecordingWhole { published: u64 },
    /// A line saying the recording misses something: the recorder's own gap check, or the
    /// launcher's `the recording lacks N published messages`.
    RecordingLacks(String),
    /// `shared memory: nothing of run R left behind`, or what was left.
    SharedMemory { clean: bool },
}

impl Line {
    pub fn parse(line: &str) -> Option<Line> {
        if let Some(rest) = line.strip_prefix("launch: ")
            && let Some((name, pid)) = rest.split_once(" started (pid ")
        {
            let pid = pid.trim_end_matches(')').parse().ok()?;
            return Some(Line::Started { name: name.to_string(), pid });
        }
        if let Some(rest) = line.strip_prefix("episode ") {
            let rest = rest.trim_start();
            let (n, account) = rest.split_once(char::is_whitespace)?;
            let episode = n.parse().ok()?;
            return Some(Line::Episode { episode, account: account.trim().to_string() });
        }
        if let Some(rest) = line.strip_prefix("recording: every published message is in it (") {
            let published = rest.split_whitespace().next()?.parse().ok()?;
            return Some(Line::RecordingWhole { published });
        }
        if line.contains("published but never reached the recorder") || line.contains("the recording lacks ")
        {
            return Some(Line::RecordingLacks(line.to_string()));
        }
        if let Some(rest) = line.strip_prefix("shared memory: ") {
            return Some(Line::SharedMemory { clean: rest.starts_with("nothing of run") });
        }
        None
    }
}

/// What the launcher said of one run.
#[derive(Clone, Debug, Default)]
pub struct Account {
    /// Each episode's accounts, in the order said.
    pub episodes: BTreeMap<u64, Vec<String>>,
    /// Starts per process (the first start and each restart).
    pub starts: BTreeMap<String, u32>,
    /// `recording: every published message is in it (N in all)`: N.
    pub published: Option<u64>,
    /// Lines saying the recording lacks something.
    pub lacks: Vec<String>,
    /// Whether the launcher found no shared memory of the run left (None: it did not say).
    pub clean: Option<bool>,
}

impl Account {
    /// Takes in one line of the launcher's output; returns what it was, if anything the soak
    /// reads.
    pub fn read(&mut self, line: &str) -> Option<Line> {
        let parsed = Line::parse(line)?;
        match &parsed {
            Line::Started { name, .. } => *self.starts.entry(name.clone()).or_default() += 1,
            Line::Episode { episode, account } => {
                self.episodes.entry(*episode).or_default().push(account.clone())
            }
            Line::RecordingWhole { published } => self.published = Some(*published),
            Line::RecordingLacks(l) => self.lacks.push(l.clone()),
            Line::SharedMemory { clean } => self.clean = Some(*clean),
        }
        Some(parsed)
    }

    /// Restarts of each process: its starts after the first.
    pub fn restarts(&self) -> BTreeMap<String, u32> {
        self.starts.iter().filter(|(_, n)| **n > 1).map(|(k, n)| (k.clone(), n - 1)).collect()
    }

    /// What an episode's account says: `Some(true)` an outcome (success or failure),
    /// `Some(false)` interrupted, `None` neither.
    pub fn kind(account: &str) -> Option<bool> {
        if account.contains("FAILED  interrupted: ") {
            Some(false)
        } else if account.contains("  success") || account.contains("  failed (") {
            Some(true)
        } else {
            None
        }
    }

    /// Episodes with an outcome (success or failure).
    pub fn finished(&self) -> usize {
        self.episodes.values().filter(|a| a.iter().any(|l| Self::kind(l) == Some(true))).count()
    }

    /// Episodes reported interrupted and nothing else.
    pub fn interrupted(&self) -> usize {
        self.episodes.values().filter(|a| a.iter().all(|l| Self::kind(l) == Some(false))).count()
    }

    /// Every guarantee the run broke, given that it was asked for `episodes`: each episode
    /// accounted for exactly once (an outcome or an interruption), the recording whole, no
    /// shared memory left.
    pub fn problems(&self, episodes: u64) -> Vec<String> {
        let mut out = Vec::new();
        for e in 1..=episodes {
            match self.episodes.get(&e).map_or(0, Vec::len) {
                1 => {}
                0 => out.push(format!("episode {e} was never accounted for")),
                n => out.push(format!("episode {e} was accounted for {n} times: {:?}", self.episodes[&e])),
            }
        }
        if let Some(extra) = self.episodes.keys().find(|&&e| e == 0 || e > episodes) {
            out.push(format!("episode {extra} was reported, of {episodes} asked for"));
        }
        for l in &self.episodes {
            for account in l.1 {
                if Self::kind(account).is_none() {
                    out.push(format!("episode {}: {account:?} is no account", l.0));
                }
            }
        }
        out.extend(self.lacks.iter().cloned());
        if self.published.is_none() && self.lacks.is_empty() {
            out.push("the launcher said nothing of the recording".into());
        }
        match self.clean {
            Some(true) => {}
            Some(false) => out.push("shared memory of the run was left behind".into()),
            None => out.push("the launcher said nothing of shared memory".into()),
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_is_the_seeds_and_draws_both_faults_over_their_lists() {
        let draw = |seed| {
            let mut s = Schedule::new(seed, &["world", "executor"], &["recorder"]);
            (0..200).map(|_| s.next_action()).collect::<Vec<_>>()
        };
        let a = draw(3);
        assert_eq!(a, draw(3));
        assert_ne!(a, draw(4));
        let kills = a.iter().filter(|x| x.fault == Fault::Kill).count();
        assert!((70..130).contains(&kills), "{kills} kills of 200");
        for x in &a {
            assert!((GAP_MS.0..=GAP_MS.1).contains(&x.after_ms));
            match x.fault {
                Fault::Kill => assert!(x.target == "world" || x.target == "executor", "{x:?}"),
                Fault::Pause { ms } => {
                    assert_eq!(x.target, "recorder");
                    assert!((PAUSE_MS.0..=PAUSE_MS.1).contains(&ms));
                }
            }
        }
        let mut only_pauses = Schedule::new(1, &[], &["world"]);
        assert!((0..20).all(|_| matches!(only_pauses.next_action().fault, Fault::Pause { .. })));
    }

    #[test]
    fn lines_are_read_as_the_launcher_prints_them() {
        assert_eq!(
            Line::parse("launch: world started (pid 4242)"),
            Some(Line::Started { name: "world".into(), pid: 4242 })
        );
        assert_eq!(
            Line::parse("episode  12  scene 3 task 0 seed 0  failed (no_ik), needs reorientation"),
            Some(Line::Episode {
                episode: 12,
                account: "scene 3 task 0 seed 0  failed (no_ik), needs reorientation".into()
            })
        );
        assert_eq!(
            Line::parse("recording: every published message is in it (114 in all)"),
            Some(Line::RecordingWhole { published: 114 })
        );
        assert_eq!(
            Line::parse("shared memory: 2 files of run r left behind: a, b"),
            Some(Line::SharedMemory { clean: false })
        );
        assert_eq!(Line::parse("[world] world: ready"), None);
    }

    fn account(lines: &[&str]) -> Account {
        let mut a = Account::default();
        for l in lines {
            a.read(l);
        }
        a
    }

    #[test]
    fn an_episode_said_twice_or_never_and_a_recording_that_lacks_are_problems() {
        let whole = [
            "recording: every published message is in it (9 in all)",
            "shared memory: nothing of run r left behind",
        ];
        let good = account(
            &[
                &[
                    "episode 1  scene 3 task 0 seed 0  success, direct",
                    "episode 2  scene 3 task 1  FAILED  interrupted: world died and was restarted",
                ][..],
                &whole[..],
            ]
            .concat(),
        );
        assert!(good.problems(2).is_empty(), "{:?}", good.problems(2));
        assert_eq!((good.finished(), good.interrupted()), (1, 1));

        let twice = account(
            &[
                &[
                    "episode 1  scene 3 task 0  FAILED  interrupted: world died and was restarted",
                    "episode 1  scene 3 task 0  FAILED  interrupted: executor died and was restarted",
                ][..],
                &whole[..],
            ]
            .concat(),
        );
        let problems = twice.problems(2);
        assert!(problems.iter().any(|p| p.contains("episode 1 was accounted for 2 times")), "{problems:?}");
        assert!(problems.iter().any(|p| p.contains("episode 2 was never accounted for")), "{problems:?}");

        let lacking = account(&[
            "episode 1  scene 3 task 0 seed 0  success, direct",
            "error: 2 message(s) were published but never reached the recorder",
            "shared memory: 1 files of run r left behind: f",
        ]);
        let problems = lacking.problems(1);
        assert_eq!(problems.len(), 2, "{problems:?}");
        // The launcher's own count of what the file lacks, as it ends the run.
        let short = account(&[
            "episode 1  scene 3 task 0 seed 0  success, direct",
            "error: the recording lacks 3 published messages: outcome 1, motion_plan 2",
            "shared memory: nothing of run r left behind",
        ]);
        let problems = short.problems(1);
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert!(problems[0].contains("lacks 3"), "{problems:?}");
    }

    #[test]
    fn restarts_are_the_starts_after_the_first() {
        let a = account(&[
            "launch: world started (pid 1)",
            "launch: executor started (pid 2)",
            "launch: world started (pid 3)",
            "launch: world started (pid 4)",
        ]);
        assert_eq!(a.restarts(), BTreeMap::from([("world".to_string(), 2)]));
    }
}
