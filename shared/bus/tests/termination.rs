//! A termination request outlives the signals that come after it. A test binary of its own: a
//! request, once made, stays for the rest of the process.

use std::time::Duration;

use bus::{Domain, Sizes, Subscriber, Waiter, Wake};
use msgs::{Outcome, Topic};
use signal_hook::consts::{SIGCONT, SIGTERM};

#[test]
fn a_sigterm_then_a_sigcont_still_ends_the_wait() {
    let domain = Domain::new(&format!("term-{}", std::process::id())).expect("domain");
    let node = domain.node("sub").expect("node");
    let sub = Subscriber::<Outcome>::new(&node, Topic::Outcome, Sizes::default()).expect("subscriber");
    let waiter = Waiter::new(&domain).expect("waiter");
    let _attached = waiter.attach(&sub).expect("attach");
    assert_eq!(waiter.wait(Duration::from_millis(20)).expect("wait"), Wake::Timeout);
    assert!(!bus::termination_requested());
    // What a process gets when the launcher asks it to end while it is stopped, and it is then
    // continued: iceoryx2 alone kept the SIGCONT and forgot the SIGTERM.
    signal_hook::low_level::raise(SIGTERM).expect("SIGTERM");
    signal_hook::low_level::raise(SIGCONT).expect("SIGCONT");
    assert!(bus::termination_requested());
    assert_eq!(waiter.wait(Duration::from_secs(5)).expect("wait"), Wake::Terminate);
    assert_eq!(
        waiter.wait(Duration::from_secs(5)).expect("wait"),
        Wake::Terminate,
        "asked once, ended for good"
    );
}
