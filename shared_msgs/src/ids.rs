//! Typed identifiers. Nodes and edges are indices into the mission graph as the
//! base station loaded it; both sides agree on them through the mission file.

use serde::{Deserialize, Serialize};

macro_rules! id_type {
    ($(#[$m:meta])* $name:ident($inner:ty)) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, Default)]
        pub struct $name(pub $inner);

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                core::fmt::Display::fmt(&self.0, f)
            }
        }
    };
}

id_type!(
    /// One robot of the team (also its link address; 0 is the base station).
    AgentId(u8)
);
id_type!(
    /// A node of the navigation graph (index in the loaded graph).
    NodeId(u16)
);
id_type!(
    /// An edge of the navigation graph (index in the loaded graph).
    EdgeId(u16)
);
id_type!(
    /// A macro-action command; unique per mission, agents deduplicate by it.
    CommandId(u32)
);
id_type!(
    /// A team planning round; results of an older epoch are stale.
    Epoch(u32)
);

impl AgentId {
    /// The link address of the base station.
    pub const BASE: AgentId = AgentId(0);
}
