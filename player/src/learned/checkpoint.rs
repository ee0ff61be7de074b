//! A policy and its normalisers as safetensors bytes, with the JSON [`PolicySpec`] in the
//! metadata; content-addressed by SHA-256 for the league. Loading checks the hash (when
//! given), the spec, and every tensor's shape, and refuses a mismatch with the reason.

use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::obs_norm::ObsNorm;
use super::spec::{PolicySpec, check_action_bound};
use crate::policy::ActorCritic;

/// Why a checkpoint was refused.
#[derive(Debug, Error)]
pub enum CheckpointError {
    /// The bytes do not hash to what was asked for.
    #[error("checkpoint bytes hash to {actual}, expected {expected}")]
    Hash {
        /// Expected SHA-256.
        expected: String,
        /// Actual SHA-256.
        actual: String,
    },
    /// Not a safetensors file with this project's metadata.
    #[error("not a policy checkpoint: {0}")]
    Format(String),
    /// The spec does not fit the network or the robot.
    #[error("checkpoint does not fit: {0}")]
    Mismatch(String),
}

/// Initial log standard deviation of a fresh policy's Gaussian (std 0.37 in action units:
/// 0.037 rad of residual noise per joint for the hierarchical family; chosen below rsl_rl's
/// std 1.0 so a fresh residual policy still plays like the planner while it explores).
pub const INIT_LOG_STD: f64 = -1.0;

/// A policy and its observation normaliser.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// What it is.
    pub spec: PolicySpec,
    /// Observation statistics.
    pub norm: ObsNorm,
    /// The scale of the critic's output: its head predicts normalised returns.
    pub value_norm: ValueNorm,
    /// The network.
    pub model: ActorCritic,
}

/// The critic's output scale: the head predicts `(return - mean) / std`, so [`Checkpoint::value`]
/// is `mean + std * head` (running return statistics kept by the learner; identity for a
/// checkpoint saved without them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ValueNorm {
    /// Mean of the returns.
    pub mean: f32,
    /// Their standard deviation.
    pub std: f32,
}

impl Default for ValueNorm {
    fn default() -> Self {
        Self {
            mean: 0.0,
            std: 1.0,
        }
    }
}

/// SHA-256 of bytes, lowercase hex ([`vocab::Sha256::of`]'s text).
pub fn sha256_hex(bytes: &[u8]) -> String {
    vocab::Sha256::of(bytes).into()
}

pub use vocab::hex;

/// A safetensors file's JSON header, and its length in bytes.
fn header(bytes: &[u8]) -> Result<(serde_json::Value, usize), CheckpointError> {
    let len = bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])) as usize)
        .ok_or_else(|| CheckpointError::Format("shorter than a safetensors header".into()))?;
    let header = bytes
        .get(8..8usize.saturating_add(len))
        .ok_or_else(|| CheckpointError::Format("truncated safetensors header".into()))?;
    let v = serde_json::from_slice(header)
        .map_err(|e| CheckpointError::Format(format!("header is not JSON: {e}")))?;
    Ok((v, len))
}

/// The metadata of a safetensors file (its JSON header's `__metadata__`).
fn metadata(bytes: &[u8]) -> Result<serde_json::Map<String, serde_json::Value>, CheckpointError> {
    header(bytes)?
        .0
        .get("__metadata__")
        .and_then(|m| m.as_object())
        .cloned()
        .ok_or_else(|| CheckpointError::Format("no metadata".into()))
}

/// The same safetensors file with its header's keys sorted (padded with spaces to a multiple
/// of 8 bytes, as the format's writers do): the store writes the metadata from a hash map, in
/// an order that changed from run to run, so the same network had different SHA-256s.
fn canonical(bytes: &[u8]) -> Result<Vec<u8>, CheckpointError> {
    let (mut h, len) = header(bytes)?;
    h.sort_all_objects();
    let mut text = serde_json::to_vec(&h).map_err(|e| CheckpointError::Format(e.to_string()))?;
    text.resize(text.len().next_multiple_of(8), b' ');
    let data = &bytes[8 + len..];
    let mut out = Vec::with_capacity(8 + text.len() + data.len());
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(data);
    Ok(out)
}

impl Checkpoint {
    /// A fresh policy (small final-layer outputs are not forced: residuals start as the
    /// network's initial outputs times the residual scales).
    pub fn init(spec: PolicySpec, device: &Device) -> Self {
        Self::init_with(spec, INIT_LOG_STD, device)
    }

    /// A fresh policy whose Gaussian starts at `init_log_std`.
    pub fn init_with(spec: PolicySpec, init_log_std: f64, device: &Device) -> Self {
        let model = spec
            .net()
            .with_init_log_std(init_log_std)
            .with_actor_out_scale(0.01)
            .init(device);
        Self {
            norm: ObsNorm::new(spec.obs_dim),
            value_norm: ValueNorm::default(),
            spec,
            model,
        }
    }

    /// State values in return units, `[batch]`: the critic's head de-normalised.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        self.model
            .value(obs)
            .mul_scalar(self.value_norm.std)
            .add_scalar(self.value_norm.mean)
    }

    /// The safetensors bytes, with the spec and normalisers as metadata; the same checkpoint
    /// always gives the same bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, CheckpointError> {
        let spec = serde_json::to_string(&self.spec)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let norm = serde_json::to_string(&self.norm)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let value_norm = serde_json::to_string(&self.value_norm)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let mut store = SafetensorsStore::from_bytes(None)
            .metadata("tt_policy_spec", spec)
            .metadata("tt_obs_norm", norm)
            .metadata("tt_value_norm", value_norm);
        self.model
            .save_into(&mut store)
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        let bytes = store
            .get_bytes()
            .map_err(|e| CheckpointError::Format(e.to_string()))?;
        canonical(&bytes)
    }

    /// Loads bytes, checking their SHA-256 when `sha256` is given, the spec, and every tensor.
    pub fn from_bytes(
        bytes: &[u8],
        sha256: Option<&str>,
        device: &Device,
    ) -> Result<Self, CheckpointError> {
        if let Some(expected) = sha256 {
            let actual = sha256_hex(bytes);
            if actual != expected {
                return Err(CheckpointError::Hash {
                    expected: expected.into(),
                    actual,
                });
            }
        }
        let meta = metadata(bytes)?;
        let field = |k: &str| {
            meta.get(k)
                .and_then(|v| v.as_str())
                .ok_or_else(|| CheckpointError::Format(format!("metadata lacks {k}")))
        };
        let spec: PolicySpec = serde_json::from_str(field("tt_policy_spec")?)
            .map_err(|e| CheckpointError::Format(format!("policy spec: {e}")))?;
        let norm: ObsNorm = serde_json::from_str(field("tt_obs_norm")?)
            .map_err(|e| CheckpointError::Format(format!("observation normaliser: {e}")))?;
        // Absent in checkpoints saved before the critic was normalised: the identity.
        check_action_bound(spec.action_bound)?;
        let value_norm: ValueNorm = match meta.get("tt_value_norm").and_then(|v| v.as_str()) {
            Some(s) => serde_json::from_str(s)
                .map_err(|e| CheckpointError::Format(format!("value normaliser: {e}")))?,
            None => ValueNorm::default(),
        };
        if !(value_norm.mean.is_finite() && value_norm.std.is_finite() && value_norm.std > 0.0) {
            return Err(CheckpointError::Format(format!(
                "value normaliser {value_norm:?} is not finite and positive"
            )));
        }
        if !(norm.count.is_finite()
            && norm.mean.iter().all(|m| m.is_finite())
            && norm.var.iter().all(|v| v.is_finite() && *v >= 0.0))
        {
            return Err(CheckpointError::Format(
                "observation normaliser is not finite (or has a negative variance)".into(),
            ));
        }
        if norm.mean.len() != spec.obs_dim || norm.var.len() != spec.obs_dim {
            return Err(CheckpointError::Mismatch(format!(
                "normaliser of {} features for a {}-feature policy",
                norm.mean.len(),
                spec.obs_dim
            )));
        }
        let mut model = spec.net().init(device);
        let mut store = SafetensorsStore::from_bytes(Some(bytes.to_vec()));
        let applied = model
            .load_from(&mut store)
            .map_err(|e| CheckpointError::Mismatch(e.to_string()))?;
        if !applied.missing.is_empty() || !applied.errors.is_empty() || !applied.unused.is_empty() {
            return Err(CheckpointError::Mismatch(format!(
                "tensors missing {:?}, unused {:?}, errors {:?}",
                applied.missing, applied.unused, applied.errors
            )));
        }
        // A non-finite weight anywhere reaches the outputs of a zero input (NaN * 0 is NaN).
        let finite = |t: Tensor<2>| {
            t.into_data()
                .convert::<f32>()
                .try_to_vec::<f32>()
                .is_ok_and(|v| v.iter().all(|x| x.is_finite()))
        };
        let zero = Tensor::<2>::zeros([1, spec.obs_dim], device);
        let mut outputs = vec![
            model.mean(zero.clone()),
            model.value(zero).unsqueeze_dim(1),
            model.log_std().unsqueeze_dim(0),
        ];
        if let Some(p) = model.predictor() {
            outputs.push(p.forward(Tensor::<2>::zeros([1, p.input_dim()], device)));
        }
        if !outputs.into_iter().all(finite) {
            return Err(CheckpointError::Format(
                "the network has non-finite weights".into(),
            ));
        }
        Ok(Self {
            spec,
            norm,
            value_norm,
            model,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_round_trip_and_refuse_tampering() {
        let device = Device::default();
        let spec = PolicySpec::hierarchical("g1", 4, vec![8, 8]);
        let mut ckpt = Checkpoint::init(spec.clone(), &device);
        ckpt.norm.update(&vec![0.5; spec.obs_dim * 3]);
        let bytes = ckpt.to_bytes().unwrap();
        // The same checkpoint, the same bytes (so the same content address).
        for _ in 0..4 {
            assert_eq!(ckpt.to_bytes().unwrap(), bytes);
        }
        let sha = sha256_hex(&bytes);
        let back = Checkpoint::from_bytes(&bytes, Some(&sha), &device).unwrap();
        assert_eq!(
            (back.spec.clone(), back.norm.clone()),
            (spec.clone(), ckpt.norm.clone())
        );
        let x = Tensor::<2>::ones([2, spec.obs_dim], &device);
        let a: Vec<f32> = ckpt.model.mean(x.clone()).into_data().try_to_vec().unwrap();
        let b: Vec<f32> = back.model.mean(x.clone()).into_data().try_to_vec().unwrap();
        assert_eq!(a, b);
        // The critic's scale travels with it: values in return units.
        assert_eq!(back.value_norm, ValueNorm::default(), "identity by default");
        ckpt.value_norm = ValueNorm {
            mean: 120.0,
            std: 35.0,
        };
        let scaled = Checkpoint::from_bytes(&ckpt.to_bytes().unwrap(), None, &device).unwrap();
        assert_eq!(scaled.value_norm, ckpt.value_norm);
        let head: Vec<f32> = ckpt
            .model
            .value(x.clone())
            .into_data()
            .try_to_vec()
            .unwrap();
        let v: Vec<f32> = scaled.value(x).into_data().try_to_vec().unwrap();
        for (h, v) in head.iter().zip(&v) {
            assert!((120.0 + 35.0 * h - v).abs() < 1e-3, "{h} -> {v}");
        }
        ckpt.value_norm.std = -1.0;
        assert!(matches!(
            Checkpoint::from_bytes(&ckpt.to_bytes().unwrap(), None, &device),
            Err(CheckpointError::Format(_))
        ));
        ckpt.value_norm = ValueNorm::default();
        // Wrong hash, flipped bytes, garbage and another shape are refused.
        assert!(matches!(
            Checkpoint::from_bytes(&bytes, Some(&"0".repeat(64)), &device),
            Err(CheckpointError::Hash { .. })
        ));
        assert!(matches!(
            Checkpoint::from_bytes(b"not a checkpoint", None, &device),
            Err(CheckpointError::Format(_))
        ));
        let other = Checkpoint::init(PolicySpec::hierarchical("g1", 4, vec![8, 16]), &device)
            .to_bytes()
            .unwrap();
        // The spec claims [8, 8] but the tensors are [8, 16]: a shape mismatch (the edit keeps
        // the header's length).
        let at = other
            .windows(6)
            .position(|w| w == b"[8,16]")
            .expect("hidden in the spec");
        let mut forged = other.clone();
        forged[at..at + 6].copy_from_slice(b"[8, 8]");
        assert!(matches!(
            Checkpoint::from_bytes(&forged, None, &device),
            Err(CheckpointError::Mismatch(_))
        ));
    }

    #[test]
    fn a_checkpoint_with_a_non_finite_weight_or_statistic_is_refused() {
        let device = Device::default();
        let ckpt = Checkpoint::init(PolicySpec::hierarchical("g1", 4, vec![8, 16]), &device);
        let bytes = ckpt.to_bytes().unwrap();
        assert!(Checkpoint::from_bytes(&bytes, None, &device).is_ok());
        // The file ends with a tensor's last f32: make it NaN, then infinite.
        for bits in [f32::NAN.to_le_bytes(), f32::INFINITY.to_le_bytes()] {
            let mut bad = bytes.clone();
            let n = bad.len();
            bad[n - 4..].copy_from_slice(&bits);
            assert!(matches!(
                Checkpoint::from_bytes(&bad, None, &device),
                Err(CheckpointError::Format(m)) if m.contains("non-finite")
            ));
        }
        let mut neg = ckpt.clone();
        neg.norm.var[0] = -1.0;
        assert!(matches!(
            Checkpoint::from_bytes(&neg.to_bytes().unwrap(), None, &device),
            Err(CheckpointError::Format(_))
        ));
    }
}
