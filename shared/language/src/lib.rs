//! The language benchmark (`reorient language`): files of hand-written sentences with the
//! answer each expects ([`phrasings`], also read by `reorient eval --sentences`), asked of
//! held-out scenes through the robot's perception and judged ([`mod@bench`]: the trials, their
//! verdicts, typed lines of `trials.jsonl` and the summary `language.json`).

pub mod bench;
pub mod phrasings;
