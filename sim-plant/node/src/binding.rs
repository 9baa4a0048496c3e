//! Which controller a base takes commands from.
//!
//! Every controller declares the liveliness token `wmr/<robot>/alive/controller/<id>` and
//! attaches its `id` to every command. The base keeps the set of live controller ids and is
//! bound to one of them: the one it found first, and after that one's token goes away the
//! smallest live id (the one that wins when two start at once). A command without the bound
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
        self.live.insert(id.to_string());
        if self.bound.is_none() {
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

    /// A controller's token went away.
    pub fn vanished(&mut self, id: &str) {
        self.live.remove(id);
        if self.bound.as_deref() == Some(id) {
            self.bound = self.live.first().cloned();
            tracing::warn!(controller = id, now_bound = ?self.bound, "bound controller gone");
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
    fn binds_to_the_first_then_to_the_smallest_live_id() {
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
        assert_eq!(b.bound(), None);
        // A restart whose new token arrives before the old one's deletion.
        b.appeared("old");
        b.appeared("new");
        b.vanished("old");
        assert!(b.admits(Some(b"new")));
    }
}
