//! Unit conventions: every physical column carries its SI unit twice, as a
//! column-name suffix (`torque_nm`) and as Parquet/Arrow field metadata
//! (`unit = "N*m"`), so a reader who never sees our docs still knows the unit.

use arrow_schema::{DataType, Field};
use std::collections::HashMap;

/// Field-metadata key holding the column's unit (UCUM-like ASCII spelling).
pub const UNIT_KEY: &str = "unit";
/// Field-metadata key holding a one-line description of the column.
pub const DESCRIPTION_KEY: &str = "description";

/// Column-name suffixes and the unit each one stands for.
///
/// Longest suffixes first, so `_rad_s` wins over `_s`. Columns without a
/// physical unit (ids, labels, counts, dimensionless ratios) carry no suffix
/// and the unit `"1"` or no unit at all.
pub const SUFFIX_UNITS: &[(&str, &str)] = &[
    ("_per_h", "1/h"),
    ("_rad_s2", "rad/s^2"),
    ("_rad_s", "rad/s"),
    ("_m_s2", "m/s^2"),
    ("_m_s", "m/s"),
    ("_kg_m3", "kg/m^3"),
    ("_n_m", "N/m"),
    ("_nm", "N*m"),
    ("_pa", "Pa"),
    ("_hz", "Hz"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_n", "N"),
    ("_a", "A"),
    ("_v", "V"),
    ("_m", "m"),
    ("_s", "s"),
    // Hours are not SI, but remaining life in hours is what engineers plan with.
    ("_h", "h"),
];

/// The unit implied by a column name's suffix, if it has one.
pub fn unit_from_suffix(name: &str) -> Option<&'static str> {
    SUFFIX_UNITS.iter().find(|(suffix, _)| name.ends_with(suffix)).map(|(_, unit)| *unit)
}

/// Builds an Arrow field with its unit and description in the field metadata.
///
/// `unit` is `None` for columns without a unit (ids, labels, flags).
pub fn field(name: &str, data_type: DataType, nullable: bool, unit: Option<&str>, description: &str) -> Field {
    let mut metadata = HashMap::new();
    if let Some(unit) = unit {
        metadata.insert(UNIT_KEY.to_string(), unit.to_string());
    }
    if !description.is_empty() {
        metadata.insert(DESCRIPTION_KEY.to_string(), description.to_string());
    }
    Field::new(name, data_type, nullable).with_metadata(metadata)
}

/// A field whose unit is taken from its name's suffix (see [`SUFFIX_UNITS`]).
///
/// # Panics
/// If the name has no known unit suffix: this is a programming error in a
/// schema definition, caught by the schema tests, never by user data.
pub fn si_field(name: &str, data_type: DataType, description: &str) -> Field {
    let unit = unit_from_suffix(name).unwrap_or_else(|| panic!("column `{name}` has no unit suffix"));
    field(name, data_type, false, Some(unit), description)
}

/// A field without a physical unit (ids, labels, flags, counts).
pub fn plain_field(name: &str, data_type: DataType, description: &str) -> Field {
    field(name, data_type, false, None, description)
}

/// The unit recorded in a field's metadata, if any.
pub fn field_unit(field: &Field) -> Option<&str> {
    field.metadata().get(UNIT_KEY).map(String::as_str)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_resolve_to_si_units() {
        assert_eq!(unit_from_suffix("t_s"), Some("s"));
        assert_eq!(unit_from_suffix("bit_speed_rad_s"), Some("rad/s"));
        assert_eq!(unit_from_suffix("axial_accel_m_s2"), Some("m/s^2"));
        assert_eq!(unit_from_suffix("surface_torque_nm"), Some("N*m"));
        assert_eq!(unit_from_suffix("hook_load_n"), Some("N"));
        assert_eq!(unit_from_suffix("motor_current_a"), Some("A"));
        assert_eq!(unit_from_suffix("sigma_eq_pa"), Some("Pa"));
        assert_eq!(unit_from_suffix("damage_per_h"), Some("1/h"));
        assert_eq!(unit_from_suffix("life_h"), Some("h"));
        assert_eq!(unit_from_suffix("label"), None);
    }

    #[test]
    fn field_carries_unit_metadata() {
        let f = si_field("torque_nm", DataType::Float64, "torque");
        assert_eq!(field_unit(&f), Some("N*m"));
        assert_eq!(f.metadata().get(DESCRIPTION_KEY).unwrap(), "torque");
    }
}
