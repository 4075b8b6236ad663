//! The loop of a two-input stage (perception, grasp, sampler): gather one episode's message of
//! each input topic, do the work into a loaned output sample, publish, repeat until SIGTERM.
//! Inputs are held as samples in shared memory until their partner arrives: nothing is copied.

use std::fmt::Debug;
use std::time::Duration;

use bus::{Sample, Wake};
use iceoryx2::prelude::ZeroCopySend;
use msgs::{Message, Topic, Zeroable};
use pipeline::clock::now_ns;
use pipeline::join::Gather;

use crate::{GraphError, Process, stamp};

struct Parts<A: Debug + ZeroCopySend + 'static, B: Debug + ZeroCopySend + 'static> {
    a: Option<Sample<A>>,
    b: Option<Sample<B>>,
}

impl<A: Debug + ZeroCopySend, B: Debug + ZeroCopySend> Default for Parts<A, B> {
    fn default() -> Self {
        Parts { a: None, b: None }
    }
}

/// What a stage's loop did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Served {
    pub episodes: u64,
    /// Episodes whose inputs never all arrived (a newer episode came first).
    pub abandoned: u64,
    /// Inputs of episodes older than the one being gathered.
    pub late: u64,
}

/// Serves until a termination signal. `work(a, b, out)` fills the output's body (its header is
/// set here from `a`'s: episode, seed, capture time) and may return a line to log.
pub fn serve<A, B, O>(
    process: &Process,
    output: Topic,
    mut work: impl FnMut(&A, &B, &mut O) -> Option<String>,
) -> Result<Served, GraphError>
where
    A: Message + Debug + ZeroCopySend + 'static,
    B: Message + Debug + ZeroCopySend + 'static,
    O: Message + Debug + ZeroCopySend + Zeroable + 'static,
{
    let sub_a = process.subscriber::<A>(A::TOPIC)?;
    let sub_b = process.subscriber::<B>(B::TOPIC)?;
    let out = process.publisher::<O>(output)?;
    let _a = process.waiter.attach(&sub_a)?;
    let _b = process.waiter.attach(&sub_b)?;
    process.ready()?;
    let name = process.env.name.clone();
    let mut gather = Gather::<Parts<A, B>>::default();
    let mut served = Served::default();
    loop {
        if process.wait(Duration::from_secs(1))? == Wake::Terminate {
            return Ok(served);
        }
        loop {
            let mut got = false;
            if let Some(s) = sub_a.receive()? {
                Message::header(&*s).check(A::TOPIC)?;
                if let Some(p) = gather.parts(Message::header(&*s).episode) {
                    p.a = Some(s);
                }
                got = true;
            }
            if let Some(s) = sub_b.receive()? {
                Message::header(&*s).check(B::TOPIC)?;
                if let Some(p) = gather.parts(Message::header(&*s).episode) {
                    p.b = Some(s);
                }
                got = true;
            }
            for e in gather.abandoned.drain(..) {
                served.abandoned += 1;
                eprintln!("{name}: episode {e} abandoned: a newer episode arrived before all its inputs");
            }
            for e in gather.late.drain(..) {
                served.late += 1;
                eprintln!("{name}: episode {e}: late input dropped (a newer episode is in progress)");
            }
            if let Some((_, Parts { a: Some(a), b: Some(b) })) =
                gather.take_if(|p| p.a.is_some() && p.b.is_some())
            {
                let start = now_ns();
                let mut note = None;
                out.publish_in_place(|o| {
                    note = work(&a, &b, o);
                    *o.header_mut() = stamp(output, Message::header(&*a), served.episodes, start);
                })?;
                if let Some(note) = note {
                    eprintln!("{name}: episode {}: {note}", Message::header(&*a).episode);
                }
                served.episodes += 1;
            }
            if !got {
                break;
            }
        }
    }
}
