//! The string inventory: which components the string holds, the monitored location each takes
//! its damage from, and the damage each had accumulated before the batch.
//!
//! Parsed from the text of an inventory file (`datasets/inventory/*.toml`); reading the file is
//! the caller's (the `life` stage).

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::LifeError;

/// The `[inventory]` table of an inventory file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InventoryMeta {
    /// Name of the string.
    pub name: String,
    /// What the string is.
    #[serde(default)]
    pub description: String,
    /// The location file whose location names the components use.
    #[serde(default)]
    pub locations: Option<PathBuf>,
}

/// One `[[components]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Component {
    /// Unique component id.
    pub id: String,
    /// Component type (bit sub, drill collar, drill pipe, ...).
    #[serde(rename = "type")]
    pub kind: String,
    /// Monitored location (a `[locations.<name>]` of the location file) whose damage it takes.
    pub location: String,
    /// Where the component sits in the string (free text, e.g. "joint 3 above the bit").
    #[serde(default)]
    pub position: Option<String>,
    /// Serial number.
    #[serde(default)]
    pub serial: Option<String>,
    /// Miner damage accumulated before this batch (default 0; failure at 1).
    #[serde(default)]
    pub prior_damage: f64,
}

/// An inventory: `datasets/inventory/*.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Inventory {
    /// `[inventory]`.
    pub inventory: InventoryMeta,
    /// `[[components]]`.
    pub components: Vec<Component>,
}

impl Inventory {
    /// Parses the text of an inventory file and [checks](Inventory::check) it.
    pub fn parse(text: &str) -> Result<Inventory, LifeError> {
        let inv: Inventory = toml::from_str(text).map_err(|e| LifeError::InventorySyntax(e.to_string()))?;
        inv.check()?;
        Ok(inv)
    }

    /// At least one component; ids non-empty and unique; every component names a location;
    /// prior damage finite and ≥ 0. Errors name the key (`components[2].prior_damage`).
    pub fn check(&self) -> Result<(), LifeError> {
        let bad = |i: usize, key: &str, reason: String| LifeError::InvalidInventory {
            key: format!("components[{i}].{key}"),
            reason,
        };
        if self.components.is_empty() {
            return Err(LifeError::NoComponents);
        }
        let mut ids = BTreeSet::new();
        for (i, c) in self.components.iter().enumerate() {
            if c.id.is_empty() {
                return Err(bad(i, "id", "must not be empty".into()));
            }
            if !ids.insert(c.id.as_str()) {
                return Err(bad(i, "id", format!("`{}` is listed twice; component ids must be unique", c.id)));
            }
            if c.location.is_empty() {
                return Err(bad(i, "location", "must name a monitored location".into()));
            }
            if !(c.prior_damage.is_finite() && c.prior_damage >= 0.0) {
                return Err(bad(
                    i,
                    "prior_damage",
                    format!("must be a Miner damage >= 0 (failure at 1), got {}", c.prior_damage),
                ));
            }
        }
        Ok(())
    }

    /// The distinct locations the components use, sorted.
    pub fn locations(&self) -> Vec<String> {
        let set: BTreeSet<&str> = self.components.iter().map(|c| c.location.as_str()).collect();
        set.into_iter().map(str::to_string).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = "[inventory]\nname = \"rig\"\n\n[[components]]\nid = \"A\"\ntype = \"collar\"\nlocation = \
                       \"pipe_mid\"\nprior_damage = 0.25\n\n[[components]]\nid = \"B\"\ntype = \"sub\"\nlocation = \
                       \"bit_sub\"\n";

    #[test]
    fn parses_defaults_and_sorted_locations() {
        let inv = Inventory::parse(TWO).unwrap();
        assert_eq!(inv.inventory.name, "rig");
        assert_eq!(inv.components.len(), 2);
        assert_eq!(inv.components[0].prior_damage, 0.25);
        assert_eq!(inv.components[1].prior_damage, 0.0);
        assert_eq!(inv.components[1].position, None);
        assert_eq!(inv.locations(), ["bit_sub", "pipe_mid"]);
    }

    #[test]
    fn errors_name_the_key() {
        let e = Inventory::parse(&TWO.replace("id = \"B\"", "id = \"A\"")).unwrap_err();
        assert_eq!(e.to_string(), "components[1].id: `A` is listed twice; component ids must be unique");
        let e = Inventory::parse(&TWO.replace("0.25", "-1.0")).unwrap_err();
        assert_eq!(e.to_string(), "components[0].prior_damage: must be a Miner damage >= 0 (failure at 1), got -1");
        let e = Inventory::parse(&TWO.replace("location = \"bit_sub\"", "location = \"\"")).unwrap_err();
        assert!(matches!(e, LifeError::InvalidInventory { ref key, .. } if key == "components[1].location"), "{e}");
        let e = Inventory::parse("components = []\n[inventory]\nname = \"x\"\n").unwrap_err();
        assert!(matches!(e, LifeError::NoComponents), "{e}");
        let e = Inventory::parse(&TWO.replace("prior_damage", "prior_damge")).unwrap_err();
        assert!(matches!(e, LifeError::InventorySyntax(_)), "{e}");
    }
}
