//! What a recorder received and wrote, per topic.

use std::fmt;

use msgs::Topic;

use crate::layout::index;

/// One topic's tally.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TopicCounts {
    /// Messages `Recorder::record` accepted.
    pub received: u64,
    /// Messages the writer thread wrote to the lossless channel.
    pub written: u64,
    /// Payload bytes of those messages.
    pub bytes: u64,
}

/// Per-topic tallies of one recording, and the number of Foxglove view messages written.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    topics: [TopicCounts; Topic::ALL.len()],
    /// Messages written to the Foxglove channels (0 without `foxglove`).
    pub foxglove_messages: u64,
}

impl Counts {
    /// The tally of `topic`.
    pub fn get(&self, topic: Topic) -> TopicCounts {
        self.topics[index(topic)]
    }

    pub(crate) fn get_mut(&mut self, topic: Topic) -> &mut TopicCounts {
        &mut self.topics[index(topic)]
    }

    /// Every topic's tally, in pipeline order.
    pub fn iter(&self) -> impl Iterator<Item = (Topic, TopicCounts)> + '_ {
        Topic::ALL.into_iter().zip(self.topics.iter().copied())
    }

    /// Every received message was written.
    pub fn complete(&self) -> bool {
        self.topics.iter().all(|c| c.received == c.written)
    }
}

impl fmt::Display for Counts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{:<22} {:>9} {:>9} {:>14}", "topic", "received", "written", "bytes")?;
        for (topic, c) in self.iter() {
            let mark = if c.received == c.written { "" } else { "  <- lost" };
            writeln!(
                f,
                "{:<22} {:>9} {:>9} {:>14}{mark}",
                topic.service_name(),
                c.received,
                c.written,
                c.bytes
            )?;
        }
        write!(f, "{:<22} {:>9} {:>9}", "foxglove views", "", self.foxglove_messages)
    }
}
