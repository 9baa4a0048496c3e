//! Which controller a base takes commands from.
//!
//! Every controller declares the liveliness token `wmr/<robot>/alive/controller/<id>` and
//! attaches its `id` to every command. The base keeps the set of live controller ids and is
//! bound to one of them: the one it found first, and after that one's token goes away the
//! smallest other live id (the one that wins when two start at once); with no other live, a
//! controller whose token went away stays bound until another appears (a restarted one). A command without the bound
//! id attached is not applied, whatever it says: a second controller or a stray publisher on
//! the torque key cannot steer the robot. (Anyone who can read the torque stream can copy the
//! id: on a network with untrusted peers, access control decides who may publish `torque`,
//! `docs/deployment.md`.)

use std::collections::BTreeSet;

/// The live controller ids of one robot and the one bound.
#[derive(Debug, Clone, Default)]
pub struct Binding {
    live: BTreeSet<String>,
    bound: Option<String>,
}

impl Binding {
    /// A controller's token appeared.
    pub fn appeared(&mut self, id: &str) {
        let bound_gone = self.bound.as_ref().is_some_and(|b| !self.live.contains(b));
        self.live.insert(id.to_string());
        if self.bound.is_none() || bound_gone {
            self.bound = Some(id.to_string());
            tracing::info!(controller = id, "bound to controller");
        } else if self.bound.as_deref() != Some(id) {
            tracing::warn!(
                controller = id,
                bound = ?self.bound,
                "a second controller appeared for this robot; its commands are ignored"
            );
        }
    }

    /// A controller's token went away. The binding moves to another live controller if
    /// there is one; with none, it stays (a dead controller sends nothing, and Zenoh may
    /// report a token gone while its route changes and then present again).
    pub fn vanished(&mut self, id: &str) {
        self.live.remove(id);
        if self.bound.as_deref() == Some(id) {
            if let Some(next) = self.live.first().cloned() {
                tracing::warn!(controller = id, now_bound = %next, "bound controller gone; bound to the next live one");
                self.bound = Some(next);
            } else {
                tracing::info!(
                    controller = id,
                    "bound controller's token gone; still bound until another appears"
                );
            }
        }
    }

    /// The bound controller's id.
    pub fn bound(&self) -> Option<&str> {
        self.bound.as_deref()
    }

    /// Whether a command with `attachment` comes from the bound controller.
    pub fn admits(&self, attachment: Option<&[u8]>) -> bool {
        matches!((self.bound(), attachment), (Some(b), Some(a)) if b.as_bytes() == a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binds_to_the_first_then_to_the_smallest_live_id_and_stays_with_none_left() {
        let mut b = Binding::default();
        assert!(!b.admits(Some(b"c1")), "nothing bound yet");
        b.appeared("c2");
        b.appeared("c1");
        assert!(b.admits(Some(b"c2")));
        assert!(!b.admits(Some(b"c1")), "the second controller");
        assert!(!b.admits(None), "no identity");
        b.vanished("c2");
        assert!(b.admits(Some(b"c1")), "the other one takes over");
        b.vanished("c1");
        assert!(b.admits(Some(b"c1")), "none left: still bound");
        b.appeared("c1");
        assert!(b.admits(Some(b"c1")), "present again");
        // A restart: the new token appears after the old one's deletion, or before it.
        b.vanished("c1");
        b.appeared("new");
        assert!(b.admits(Some(b"new")) && !b.admits(Some(b"c1")));
        b.appeared("newer");
        b.vanished("new");
        assert!(b.admits(Some(b"newer")));
    }
}
