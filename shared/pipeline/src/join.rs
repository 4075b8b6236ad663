//! Gathering one episode's messages that arrive on several topics.
//!
//! A process keeps the parts of one episode (the graph runs one at a time in lock-step; at a
//! fixed rate a newer episode may overtake). A part of a newer episode starts that episode and
//! abandons the incomplete older one; a part of an older episode than the one held is late.
//! Both are counted and reported by the caller, never dropped silently.

/// The parts `S` of the episode being gathered.
#[derive(Debug)]
pub struct Gather<S> {
    current: Option<(u64, S)>,
    /// Episodes abandoned incomplete, with what they had.
    pub abandoned: Vec<u64>,
    /// Messages of episodes older than the one being gathered.
    pub late: Vec<u64>,
}

impl<S: Default> Default for Gather<S> {
    fn default() -> Self {
        Gather { current: None, abandoned: Vec::new(), late: Vec::new() }
    }
}

impl<S: Default> Gather<S> {
    /// The parts of `episode`, or None (counted late) for an episode older than the current one.
    pub fn parts(&mut self, episode: u64) -> Option<&mut S> {
        match &self.current {
            Some((e, _)) if *e > episode => {
                self.late.push(episode);
                return None;
            }
            Some((e, _)) if *e < episode => {
                self.abandoned.push(*e);
                self.current = None;
            }
            _ => {}
        }
        let (_, s) = self.current.get_or_insert_with(|| (episode, S::default()));
        Some(s)
    }

    /// Takes the current episode's parts when `complete` says they are.
    pub fn take_if(&mut self, complete: impl Fn(&S) -> bool) -> Option<(u64, S)> {
        if self.current.as_ref().is_some_and(|(_, s)| complete(s)) { self.current.take() } else { None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default, Debug)]
    struct Two(Option<u8>, Option<u8>);

    #[test]
    fn newer_episodes_abandon_and_older_ones_are_late() {
        let mut g = Gather::<Two>::default();
        g.parts(1).expect("new").0 = Some(1);
        assert!(g.take_if(|s| s.0.is_some() && s.1.is_some()).is_none());
        g.parts(2).expect("newer").0 = Some(2);
        assert_eq!(g.abandoned, vec![1]);
        assert!(g.parts(1).is_none());
        assert_eq!(g.late, vec![1]);
        g.parts(2).expect("same").1 = Some(3);
        let (e, s) = g.take_if(|s| s.0.is_some() && s.1.is_some()).expect("complete");
        assert_eq!((e, s.0, s.1), (2, Some(2), Some(3)));
        assert!(g.take_if(|_| true).is_none());
    }
}
