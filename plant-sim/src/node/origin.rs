//! Who may answer (docs/wire.md): the plant applies commands from one iceoryx2 publisher, the
//! one the controller announced (`fnn-hil/RUN/controller-publisher`, read while the plant
//! waits for the controller), or failing an announcement the first that sent one. A command from any other publisher is an intrusion:
//! counted, never applied, and the run fails.

use serde::{Deserialize, Serialize};

/// The commands that came from a publisher other than the controller's.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Intrusions {
    /// How many were refused.
    pub count: u64,
    /// The last intruder's publisher id (hex), when there was one.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "hex_id")]
    pub last_publisher: Option<u128>,
    /// The publisher commands were taken from (hex), when one answered.
    #[serde(default, skip_serializing_if = "Option::is_none", with = "hex_id")]
    pub controller_publisher: Option<u128>,
    /// The controller announced its publisher (false: the first to answer was pinned).
    #[serde(default)]
    pub announced: bool,
}

/// The pinned publisher and the intrusions against it.
#[derive(Debug, Default)]
pub struct Origin {
    intrusions: Intrusions,
}

impl Origin {
    /// Expecting the publisher the controller announced (read before the loop, so the
    /// per-sample path does no I/O), or with None the first one to answer.
    pub fn expecting(announced: Option<u128>) -> Self {
        Self {
            intrusions: Intrusions {
                controller_publisher: announced,
                announced: announced.is_some(),
                ..Intrusions::default()
            },
        }
    }

    /// Whether a command from `publisher` may be applied (allocation-free).
    pub fn admits(&mut self, publisher: u128) -> bool {
        let pinned = *self
            .intrusions
            .controller_publisher
            .get_or_insert(publisher);
        if pinned == publisher {
            return true;
        }
        self.intrusions.count += 1;
        self.intrusions.last_publisher = Some(publisher);
        false
    }

    /// What was refused.
    pub fn intrusions(&self) -> Intrusions {
        self.intrusions
    }
}

/// `Option<u128>` as a hex string (JSON numbers stop at 2^53).
mod hex_id {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(id: &Option<u128>, s: S) -> Result<S::Ok, S::Error> {
        match id {
            Some(v) => s.serialize_str(&format!("{v:x}")),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u128>, D::Error> {
        let text: Option<String> = Option::deserialize(d)?;
        text.map(|t| u128::from_str_radix(&t, 16).map_err(serde::de::Error::custom))
            .transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_announced_publisher_is_pinned_and_every_other_is_refused() {
        let mut origin = Origin::expecting(Some(5));
        assert!(!origin.admits(7));
        assert!(origin.admits(5));
        assert!(!origin.admits(7));
        let i = origin.intrusions();
        assert_eq!((i.count, i.last_publisher, i.announced), (2, Some(7), true));
        let json = serde_json::to_string(&i).unwrap();
        assert_eq!(serde_json::from_str::<Intrusions>(&json).unwrap(), i);
    }

    #[test]
    fn without_an_announcement_the_first_to_answer_is_pinned() {
        let mut origin = Origin::expecting(None);
        assert!(origin.admits(3));
        assert!(!origin.admits(4));
        assert_eq!(origin.intrusions().controller_publisher, Some(3));
        assert!(!origin.intrusions().announced);
    }
}
