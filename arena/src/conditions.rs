//! Named evaluation conditions as data: each is a set of `[serve]` and `[mocap]` fields laid over
//! an arena config (the league's, or the defaults). The built-in ones live in
//! `arena/conditions.toml`; a user's file adds to them.

use std::collections::BTreeMap;

use serde::Deserialize;
use vocab::ConditionName;

use crate::config::ArenaConfig;
use crate::error::ArenaError;

/// The built-in conditions file.
pub const BUILTIN_TOML: &str = include_str!("../conditions.toml");

/// Sections of the arena config a condition may set.
pub const SECTIONS: [&str; 2] = ["serve", "mocap"];

/// Longest condition name (bytes).
pub const NAME_BYTES_MAX: usize = vocab::CONDITION_NAME_BYTES_MAX;

/// One condition: what it is, and the fields it replaces.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// What the condition is.
    pub description: String,
    /// `[serve]` fields it replaces.
    #[serde(default)]
    pub serve: toml::Table,
    /// `[mocap]` fields it replaces.
    #[serde(default)]
    pub mocap: toml::Table,
}

/// A set of named conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    by_name: BTreeMap<ConditionName, Condition>,
}

impl Default for Conditions {
    fn default() -> Self {
        Self::builtin()
    }
}

impl Conditions {
    /// The built-in conditions (`original`, `narrowed`, `faster`).
    pub fn builtin() -> Self {
        Self::parse(BUILTIN_TOML).expect("built-in conditions parse")
    }

    /// The conditions of a file's text alone, each checked against the default arena config.
    pub fn parse(text: &str) -> Result<Self, ArenaError> {
        // Each name is checked as it is read (`ConditionName`).
        let by_name: BTreeMap<ConditionName, Condition> = toml::from_str(text)
            .map_err(|e| ArenaError::Config(format!("conditions TOML: {e}")))?;
        let me = Self { by_name };
        for name in me.by_name.keys() {
            me.apply(&ArenaConfig::default(), name.as_str())?;
        }
        Ok(me)
    }

    /// The built-in conditions with a file's added (a name in both takes the file's).
    pub fn builtin_and(text: &str) -> Result<Self, ArenaError> {
        let mut me = Self::builtin();
        me.by_name.extend(Self::parse(text)?.by_name);
        Ok(me)
    }

    /// The names as their type, sorted.
    pub fn condition_names(&self) -> impl Iterator<Item = &ConditionName> {
        self.by_name.keys()
    }

    /// The names, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.by_name.keys().map(ConditionName::as_str).collect()
    }

    /// One condition.
    pub fn get(&self, name: &str) -> Option<&Condition> {
        self.by_name.get(name)
    }

    /// The arena config of condition `name` over `base`: `base` with the condition's fields
    /// replaced, validated.
    pub fn apply(&self, base: &ArenaConfig, name: &str) -> Result<ArenaConfig, ArenaError> {
        let c = self.by_name.get(name).ok_or_else(|| {
            ArenaError::Config(format!(
                "unknown condition '{name}' ({})",
                self.names().join(", ")
            ))
        })?;
        let mut value = toml::Table::try_from(base)
            .map_err(|e| ArenaError::Config(format!("arena config: {e}")))?;
        for (section, fields) in SECTIONS.iter().zip([&c.serve, &c.mocap]) {
            let Some(toml::Value::Table(t)) = value.get_mut(*section) else {
                return Err(ArenaError::Config(format!(
                    "arena config lacks [{section}]"
                )));
            };
            for (k, v) in fields {
                if !t.contains_key(k) {
                    return Err(ArenaError::Config(format!(
                        "condition '{name}': [{section}] has no field '{k}'"
                    )));
                }
                t.insert(k.clone(), v.clone());
            }
        }
        let cfg: ArenaConfig = value
            .try_into()
            .map_err(|e| ArenaError::Config(format!("condition '{name}': {e}")))?;
        cfg.validate()
            .map_err(|e| ArenaError::Config(format!("condition '{name}': {e}")))?;
        Ok(cfg)
    }

    /// [`Conditions::apply`] for an evaluation against the serve machine: a match format
    /// that never ends before the evaluation's serves are played (one long match per arena).
    pub fn for_evaluation(
        &self,
        base: &ArenaConfig,
        name: &str,
    ) -> Result<ArenaConfig, ArenaError> {
        let mut cfg = self.apply(base, name)?;
        cfg.rules.format = crate::config::MatchFormat::FirstTo {
            points: EVALUATION_POINTS,
        };
        cfg.rules.max_consecutive_lets = EVALUATION_POINTS;
        Ok(cfg)
    }
}

/// Points (and consecutive lets) an evaluation arena's match allows: more than any evaluation
/// serves, so the serves, not the match format, end it.
pub const EVALUATION_POINTS: u32 = 1_000_000;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ServeConfig;

    #[test]
    fn builtins_match_the_serve_distributions_they_name() {
        let c = Conditions::builtin();
        assert_eq!(c.names(), vec!["faster", "narrowed", "original"]);
        let base = ArenaConfig::default();
        assert_eq!(c.apply(&base, "original").unwrap(), base);
        let narrowed = c.apply(&base, "narrowed").unwrap();
        assert_eq!(narrowed.serve, ServeConfig::narrowed());
        let faster = c.apply(&base, "faster").unwrap();
        assert!((faster.serve.vx_mps[1] - 1.1 * base.serve.vx_mps[1]).abs() < 1e-9);
    }

    #[test]
    fn a_condition_keeps_what_it_does_not_name() {
        let mut base = ArenaConfig::default();
        base.serve.spin_radps = 40.0;
        let c = Conditions::builtin();
        assert_eq!(c.apply(&base, "original").unwrap().serve.spin_radps, 40.0);
        let n = c.apply(&base, "narrowed").unwrap();
        assert_eq!(n.serve.spin_radps, 40.0);
        assert_eq!(n.serve.vx_mps, [5.0, 5.6]);
        assert_ne!(
            n.hash(),
            c.apply(&ArenaConfig::default(), "narrowed").unwrap().hash()
        );
    }

    #[test]
    fn user_conditions_add_to_the_builtins_and_bad_ones_are_refused() {
        let c = Conditions::builtin_and(
            "[topspin]\ndescription = \"spin\"\nserve = { spin_radps = 60.0, launch_y_m = 0.3 }\nmocap = { noise_sigma_m = 0.004 }\n",
        )
        .unwrap();
        assert_eq!(c.names().len(), 4);
        let t = c.apply(&ArenaConfig::default(), "topspin").unwrap();
        assert_eq!(
            (
                t.serve.spin_radps,
                t.serve.launch_y_m,
                t.mocap.noise_sigma_m
            ),
            (60.0, 0.3, 0.004)
        );
        for bad in [
            "[x]\ndescription = \"\"\nserve = { nope = 1.0 }\n",
            "[x]\ndescription = \"\"\nrobot = { name = \"k1\" }\n",
            "[x]\ndescription = \"\"\nserve = { vx_mps = [7.0, 5.0] }\n",
            "[x]\ndescription = \"\"\nserve = { vx_mps = \"fast\" }\n",
            "[\"a b\"]\ndescription = \"\"\n",
            "[x]\n",
            "not toml",
        ] {
            assert!(Conditions::builtin_and(bad).is_err(), "{bad}");
        }
        assert!(c.apply(&ArenaConfig::default(), "gentle").is_err());
    }
}
