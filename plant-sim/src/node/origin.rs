//! Who may answer (docs/wire.md): the plant applies commands from one iceoryx2 publisher, the
//! one the controller announced (`fnn-hil/RUN/controller-publisher`), or failing an
//! announcement the first that sent one. A command from any other publisher is an intrusion:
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
    /// Whether a command from `publisher` may be applied. `announced` is asked once, for the
    /// first command: the controller's announcement (an Err names a malformed one).
    pub fn admits(
        &mut self,
        publisher: u128,
        announced: impl FnOnce() -> Result<Option<u128>, String>,
    ) -> Result<bool, String> {
        let pinned = match self.intrusions.controller_publisher {
            Some(p) => p,
            None => {
                let said = announced()?;
                self.intrusions.announced = said.is_some();
                *self
                    .intrusions
                    .controller_publisher
                    .insert(said.unwrap_or(publisher))
            }
        };
        if pinned == publisher {
            return Ok(true);
        }
        self.intrusions.count += 1;
        self.intrusions.last_publisher = Some(publisher);
        Ok(false)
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
        let mut origin = Origin::default();
        assert_eq!(origin.admits(7, || Ok(Some(5))), Ok(false));
        assert_eq!(origin.admits(5, || unreachable!()), Ok(true));
        assert_eq!(origin.admits(7, || unreachable!()), Ok(false));
        let i = origin.intrusions();
        assert_eq!((i.count, i.last_publisher, i.announced), (2, Some(7), true));
        let json = serde_json::to_string(&i).unwrap();
        assert_eq!(serde_json::from_str::<Intrusions>(&json).unwrap(), i);
    }

    #[test]
    fn without_an_announcement_the_first_to_answer_is_pinned() {
        let mut origin = Origin::default();
        assert_eq!(origin.admits(3, || Ok(None)), Ok(true));
        assert_eq!(origin.admits(4, || unreachable!()), Ok(false));
        assert_eq!(origin.intrusions().controller_publisher, Some(3));
        assert!(!origin.intrusions().announced);
        assert!(Origin::default().admits(1, || Err("bad".into())).is_err());
    }
}
