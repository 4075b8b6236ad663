//! One recorded message: a topic's `#[repr(C)]` bytes and the two MCAP times.

use msgs::{Header, MsgError, Topic};

/// A message as the recorder takes it and the reader gives it back.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Message {
    pub topic: Topic,
    /// When the recorder received it, ns on the shared monotonic clock (MCAP `log_time`).
    pub log_time_ns: u64,
    /// When its stage published it: the header's `stage_end_ns` (MCAP `publish_time`).
    pub publish_time_ns: u64,
    /// Exactly `msgs::bytes_of(&msg)`.
    pub data: Vec<u8>,
}

impl Message {
    /// A copy of `msg`, received at `log_time_ns`, published at its header's `stage_end_ns`.
    pub fn encode<T: msgs::Message>(msg: &T, log_time_ns: u64) -> Message {
        Message {
            topic: T::TOPIC,
            log_time_ns,
            publish_time_ns: msg.header().stage_end_ns,
            data: msgs::bytes_of(msg).to_vec(),
        }
    }

    /// The header at the start of the bytes.
    pub fn header(&self) -> Result<Header, MsgError> {
        msgs::header_of(&self.data)
    }

    /// The bytes are a whole message of `topic` in this build's schema version.
    pub fn validate(&self) -> Result<(), MsgError> {
        let expected = msgs::size_of_topic(self.topic);
        if self.data.len() != expected {
            let topic = self.topic.service_name();
            return Err(MsgError::Size { topic, got: self.data.len(), expected });
        }
        self.header()?.check(self.topic)
    }
}
