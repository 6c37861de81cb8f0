//! Reading a drive file: one table per active joint and a `[bus]` table, every error
//! naming the file, the key and its line.

use super::{Bus, Drive, DriveSpec, Drives, DrivesError, Regeneration};
use crate::description::Description;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

type Num = Option<Spanned<f64>>;

/// One table of the file: a joint's drive or the bus (which keys belong where is
/// checked after reading, so that a misplaced key is named with its line).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
    rotor_inertia: Num,
    reducer_stiffness: Num,
    reducer_damping: Num,
    reduction_ratio: Num,
    motor_torque_limit: Num,
    friction_viscous: Num,
    friction_coulomb: Num,
    torque_constant: Num,
    winding_resistance: Num,
    inverter_loss_linear: Num,
    inverter_loss_quadratic: Num,
    motor_speed_limit: Num,
    corner_speed: Num,
    torque_at_speed_limit: Num,
    supply_efficiency: Num,
    regeneration: Option<Spanned<String>>,
    regeneration_efficiency: Num,
    standby_power: Num,
}

const BUS: &str = "bus";

impl RawTable {
    /// The drive keys with their values, in file order of the doc.
    fn drive_keys(&self) -> [(&'static str, &Num); 14] {
        [
            ("rotor_inertia", &self.rotor_inertia),
            ("reducer_stiffness", &self.reducer_stiffness),
            ("reducer_damping", &self.reducer_damping),
            ("reduction_ratio", &self.reduction_ratio),
            ("motor_torque_limit", &self.motor_torque_limit),
            ("friction_viscous", &self.friction_viscous),
            ("friction_coulomb", &self.friction_coulomb),
            ("torque_constant", &self.torque_constant),
            ("winding_resistance", &self.winding_resistance),
            ("inverter_loss_linear", &self.inverter_loss_linear),
            ("inverter_loss_quadratic", &self.inverter_loss_quadratic),
            ("motor_speed_limit", &self.motor_speed_limit),
            ("corner_speed", &self.corner_speed),
            ("torque_at_speed_limit", &self.torque_at_speed_limit),
        ]
    }

    /// The bus keys with a number.
    fn bus_keys(&self) -> [(&'static str, &Num); 3] {
        [
            ("supply_efficiency", &self.supply_efficiency),
            ("regeneration_efficiency", &self.regeneration_efficiency),
            ("standby_power", &self.standby_power),
        ]
    }
}

/// Keys a drive table may leave out (0 when missing).
const OPTIONAL_DRIVE_KEYS: [&str; 4] = [
    "friction_viscous",
    "friction_coulomb",
    "inverter_loss_linear",
    "inverter_loss_quadratic",
];

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// What the reader needs to name a place.
struct Source<'a> {
    text: &'a str,
    file: &'a str,
}

impl Source<'_> {
    /// `table.key = value` out of its range: the error at the key's line (the table's
    /// when the key is missing).
    fn out_of_range(
        &self,
        keys: &[(&'static str, &Num)],
        table_at: usize,
        table: &str,
        key: &str,
        value: f64,
        rule: &str,
    ) -> DrivesError {
        let at = keys
            .iter()
            .find(|(k, _)| *k == key)
            .and_then(|(_, v)| v.as_ref())
            .map(|v| v.span().start)
            .unwrap_or(table_at);
        let message = format!("{value} must be a finite number {rule}");
        self.value(at, format!("{table}.{key}"), message)
    }

    fn value(&self, at: usize, key: String, message: String) -> DrivesError {
        DrivesError::Value {
            file: self.file.to_string(),
            line: line_of(self.text, at),
            key,
            message,
        }
    }
}

impl Drives {
    /// Read a drive file and match it to the active joints of `desc`.
    pub fn from_file(path: &Path, desc: &Description) -> Result<Self, DrivesError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| DrivesError::Read {
            file: file.clone(),
            source,
        })?;
        Self::from_str(&text, &file, desc)
    }

    /// Parse drive TOML text (`file` names it in errors).
    pub fn from_str(text: &str, file: &str, desc: &Description) -> Result<Self, DrivesError> {
        let raw: BTreeMap<Spanned<String>, Spanned<RawTable>> =
            toml::from_str(text).map_err(|e| DrivesError::Parse {
                file: file.to_string(),
                message: e.to_string(),
            })?;
        let src = Source { text, file };
        let names = desc.active_names();
        for k in raw.keys() {
            if k.get_ref() != BUS && !names.contains(&k.get_ref().as_str()) {
                return Err(DrivesError::Unknown {
                    file: file.to_string(),
                    line: line_of(text, k.span().start),
                    joint: k.get_ref().clone(),
                    urdf: desc.file.clone(),
                });
            }
        }
        let table = |name: &str| raw.iter().find(|(k, _)| k.get_ref() == name);
        let mut drives = Vec::new();
        for name in names {
            let (_, r) = table(name).ok_or_else(|| DrivesError::Missing {
                file: file.to_string(),
                joint: name.to_string(),
            })?;
            drives.push(drive(&src, name, r)?);
        }
        let (_, b) = table(BUS).ok_or_else(|| DrivesError::Missing {
            file: file.to_string(),
            joint: BUS.to_string(),
        })?;
        Ok(Drives::new(file, drives, bus(&src, b)?))
    }
}

// a joint's table => its checked drive
fn drive(src: &Source, name: &str, r: &Spanned<RawTable>) -> Result<Drive, DrivesError> {
    let at = r.span().start;
    let t = r.get_ref();
    for (key, v) in t.bus_keys() {
        if let Some(v) = v {
            let message = format!("is a [{BUS}] key, not a drive's");
            return Err(src.value(v.span().start, format!("{name}.{key}"), message));
        }
    }
    if let Some(v) = &t.regeneration {
        let message = format!("is a [{BUS}] key, not a drive's");
        return Err(src.value(v.span().start, format!("{name}.regeneration"), message));
    }
    let keys = t.drive_keys();
    let mut values = [0.0; 14];
    for (i, (key, v)) in keys.iter().enumerate() {
        match v {
            Some(v) => values[i] = *v.get_ref(),
            None if OPTIONAL_DRIVE_KEYS.contains(key) => values[i] = 0.0,
            None => {
                let message = "missing (every drive needs it; see the shipped file)".into();
                return Err(src.value(at, format!("{name}.{key}"), message));
            }
        }
    }
    let spec = DriveSpec {
        joint: name.to_string(),
        rotor_inertia: values[0],
        stiffness: values[1],
        damping: values[2],
        ratio: values[3],
        torque_limit: values[4],
        friction_viscous: values[5],
        friction_coulomb: values[6],
        torque_constant: values[7],
        winding_resistance: values[8],
        inverter_loss_linear: values[9],
        inverter_loss_quadratic: values[10],
        speed_limit: values[11],
        corner_speed: values[12],
        torque_at_speed_limit: values[13],
    };
    Drive::new(spec).map_err(|e| src.out_of_range(&keys, at, name, e.key, e.value, e.rule))
}

// the [bus] table => the checked bus
fn bus(src: &Source, r: &Spanned<RawTable>) -> Result<Bus, DrivesError> {
    let at = r.span().start;
    let t = r.get_ref();
    for (key, v) in t.drive_keys() {
        if let Some(v) = v {
            let message = "is a drive's key, not a [bus] key".to_string();
            return Err(src.value(v.span().start, format!("{BUS}.{key}"), message));
        }
    }
    let keys = t.bus_keys();
    let mut values = [0.0; 3];
    for (i, (key, v)) in keys.iter().enumerate() {
        match v {
            Some(v) => values[i] = *v.get_ref(),
            None => {
                let message = "missing (see the shipped file)".to_string();
                return Err(src.value(at, format!("{BUS}.{key}"), message));
            }
        }
    }
    let policy = match &t.regeneration {
        None => {
            let message = "missing: \"brake_resistor\" or \"regenerate\"".to_string();
            return Err(src.value(at, format!("{BUS}.regeneration"), message));
        }
        Some(p) => Regeneration::from_name(p.get_ref()).ok_or_else(|| {
            let message = format!(
                "unknown policy '{}': \"brake_resistor\" or \"regenerate\"",
                p.get_ref()
            );
            src.value(p.span().start, format!("{BUS}.regeneration"), message)
        })?,
    };
    Bus::new(values[0], policy, values[1], values[2])
        .map_err(|e| src.out_of_range(&keys, at, BUS, e.key, e.value, e.rule))
}
