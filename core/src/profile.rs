//! Device profiles: the per-robot hardware a controller runs on.
//!
//! A profile file (`profiles/*.toml`) names the device and overrides any of
//! the `[device]` defaults of the parameter set; everything it leaves out
//! keeps the paper's value. The three shipped profiles are embedded, so
//! `baseline`, `drv1`, `mrv2` and `depth64` work from any directory; any other argument
//! is read as a path.

use crate::params::Params;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shipped profiles, by name.
pub const BUILTIN: [(&str, &str); 4] = [
    ("baseline", include_str!("../../profiles/baseline.toml")),
    ("drv1", include_str!("../../profiles/drv1.toml")),
    ("mrv2", include_str!("../../profiles/mrv2.toml")),
    ("depth64", include_str!("../../profiles/depth64.toml")),
];

pub use crate::params::PerceptionKind;

/// A resolved device: every value set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DeviceProfile {
    pub name: String,
    pub description: String,
    pub max_velocity: f32,
    pub attractor_range: f32,
    pub obstacle_range: f32,
    pub robot_range: f32,
    pub comm_range: f32,
    pub clearance: f32,
    pub body_radius: f32,
    pub perception: PerceptionKind,
    pub sonar_max_range: f32,
    /// The robot carries a depth camera: each step the arena renders a
    /// [`crate::wire::DepthImage`] from its pose and publishes it beside the
    /// slice. The controller does not read it, so it changes no run.
    /// (Left out of a setup when off, so that every other profile's setup
    /// reads as before.)
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub depth_camera: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProfileFile {
    name: String,
    #[serde(default)]
    description: String,
    max_velocity: Option<f32>,
    attractor_range: Option<f32>,
    obstacle_range: Option<f32>,
    robot_range: Option<f32>,
    comm_range: Option<f32>,
    clearance: Option<f32>,
    body_radius: Option<f32>,
    perception: Option<String>,
    sonar_max_range: Option<f32>,
    depth_camera: Option<bool>,
}

/// Why a profile was refused.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    #[error(
        "unknown device profile '{0}': not a built-in profile (baseline, drv1, mrv2, depth64) and no file at that path"
    )]
    Unknown(String),
    #[error("cannot read device profile {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("device profile {origin} is invalid: {message}")]
    Parse { origin: String, message: String },
    #[error("device profile {origin}: {key} = {value} is invalid: {reason}")]
    Invalid { origin: String, key: &'static str, value: String, reason: String },
}

impl DeviceProfile {
    /// The paper's simulated robot: the `[device]` defaults unchanged.
    pub fn baseline(params: &Params) -> DeviceProfile {
        DeviceProfile::load("baseline", params).expect("the built-in baseline profile is valid")
    }

    /// A built-in profile by name, or a profile file by path.
    pub fn load(name_or_path: &str, params: &Params) -> Result<DeviceProfile, ProfileError> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return DeviceProfile::from_toml(text, name_or_path, params);
        }
        let path = Path::new(name_or_path);
        if !path.is_file() {
            return Err(ProfileError::Unknown(name_or_path.to_string()));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|source| ProfileError::Io { path: name_or_path.to_string(), source })?;
        DeviceProfile::from_toml(&text, name_or_path, params)
    }

    /// Parse profile text over the parameter set's device defaults.
    pub fn from_toml(text: &str, origin: &str, params: &Params) -> Result<DeviceProfile, ProfileError> {
        let file: ProfileFile = toml::from_str(text)
            .map_err(|e| ProfileError::Parse { origin: origin.to_string(), message: e.message().to_string() })?;
        let d = &params.device;
        let perception_text = file.perception.unwrap_or_else(|| d.perception.value.clone());
        let invalid = |key: &'static str, value: String, reason: &str| ProfileError::Invalid {
            origin: origin.to_string(),
            key,
            value,
            reason: reason.to_string(),
        };
        let perception = PerceptionKind::parse(&perception_text)
            .ok_or_else(|| invalid("perception", perception_text.clone(), "expected 'ideal' or 'sonar24'"))?;
        let profile = DeviceProfile {
            name: file.name,
            description: file.description,
            max_velocity: file.max_velocity.unwrap_or(d.max_velocity.value),
            attractor_range: file.attractor_range.unwrap_or(d.attractor_range.value),
            obstacle_range: file.obstacle_range.unwrap_or(d.obstacle_range.value),
            robot_range: file.robot_range.unwrap_or(d.robot_range.value),
            comm_range: file.comm_range.unwrap_or(d.comm_range.value),
            clearance: file.clearance.unwrap_or(d.clearance.value),
            body_radius: file.body_radius.unwrap_or(d.body_radius.value),
            perception,
            sonar_max_range: file.sonar_max_range.unwrap_or(d.sonar_max_range.value),
            depth_camera: file.depth_camera.unwrap_or(false),
        };
        let window_range = crate::wire::GRAZE_WINDOW_RADIUS as f32 * params.world.graze_cell.value;
        for (key, v, max) in [
            ("max_velocity", profile.max_velocity, f32::INFINITY),
            ("attractor_range", profile.attractor_range, window_range),
            ("obstacle_range", profile.obstacle_range, f32::INFINITY),
            ("robot_range", profile.robot_range, f32::INFINITY),
            ("comm_range", profile.comm_range, f32::INFINITY),
            ("sonar_max_range", profile.sonar_max_range, f32::INFINITY),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(key, v.to_string(), "must be a positive finite number"));
            }
            if v > max {
                return Err(invalid(
                    key,
                    v.to_string(),
                    &format!("exceeds {max} ft, the range the fixed-size graze window of a perception slice can carry"),
                ));
            }
        }
        for (key, v) in [("clearance", profile.clearance), ("body_radius", profile.body_radius)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(key, v.to_string(), "must be a non-negative finite length"));
            }
        }
        Ok(profile)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_resolve() {
        let p = Params::builtin();
        let b = DeviceProfile::load("baseline", &p).unwrap();
        assert_eq!((b.max_velocity, b.attractor_range, b.comm_range, b.clearance), (2.0, 20.0, 100.0, 0.0));
        assert_eq!(b.perception, PerceptionKind::Ideal);
        assert!(!b.depth_camera);
        // The depth profile is the baseline robot with a camera.
        let d = DeviceProfile::load("depth64", &p).unwrap();
        assert!(d.depth_camera);
        assert_eq!(
            DeviceProfile { name: b.name.clone(), description: b.description.clone(), depth_camera: false, ..d },
            b
        );
        for name in ["drv1", "mrv2"] {
            let d = DeviceProfile::load(name, &p).unwrap();
            assert_eq!(d.perception, PerceptionKind::Sonar24);
            assert_eq!((d.attractor_range, d.clearance), (10.0, 2.0));
        }
    }

    #[test]
    fn unknown_and_bad_profiles_are_named() {
        let p = Params::builtin();
        let e = DeviceProfile::load("nosuch", &p).unwrap_err().to_string();
        assert!(e.contains("nosuch"), "{e}");
        let e = DeviceProfile::from_toml("name = \"x\"\nclearance = -1.0\n", "x.toml", &p).unwrap_err().to_string();
        assert!(e.contains("clearance") && e.contains("-1"), "{e}");
        let e =
            DeviceProfile::from_toml("name = \"x\"\nperception = \"lidar\"\n", "x.toml", &p).unwrap_err().to_string();
        assert!(e.contains("lidar"), "{e}");
        let e = DeviceProfile::from_toml("name = \"x\"\nwheels = 3\n", "x.toml", &p).unwrap_err().to_string();
        assert!(e.contains("wheels"), "{e}");
        let e =
            DeviceProfile::from_toml("name = \"x\"\nattractor_range = 50.0\n", "x.toml", &p).unwrap_err().to_string();
        assert!(e.contains("attractor_range"), "{e}");
    }
}
