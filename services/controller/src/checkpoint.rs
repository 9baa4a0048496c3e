//! Checkpoints: what the controller learned survives a restart.
//!
//! [`Learned`]: the FWNN weights (or the ASMC gains) and, as warm-start priors dated by the
//! sample time, the slip estimate and the integral state (see `docs/control.md`, "Checkpoint
//! and warm start"). A checkpoint of the earlier FWNN-only format still loads.
//!
//! One JSON file per robot, `<dir>/<robot>.fwnn.json`, written atomically (temporary file,
//! then rename) so a crash mid-write leaves the previous checkpoint intact. A checkpoint whose
//! shape does not fit the configured network is refused with a clear log line and the
//! controller starts cold.

use std::path::{Path, PathBuf};

use wmr_control::{Controller, Learned};

/// File of `robot`'s checkpoint in `dir`.
pub fn path(dir: &Path, robot: &str) -> PathBuf {
    dir.join(format!("{robot}.fwnn.json"))
}

/// Writes `weights` to `file` atomically: to a temporary file, flushed to disk (`fsync`) so
/// that the rename can never publish a file whose data a power loss would leave empty or torn,
/// then renamed over `file`.
pub fn save(file: &Path, weights: &Learned) -> std::io::Result<()> {
    use std::io::Write;
    if let Some(parent) = file.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let tmp = file.with_extension("json.tmp");
    let text = serde_json::to_string(weights).map_err(std::io::Error::other)?;
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(text.as_bytes())?;
    f.sync_all()?;
    drop(f);
    std::fs::rename(&tmp, file)
}

/// Saves the controller's learned state, if it has any. Logs the outcome.
pub fn save_controller(file: &Path, controller: &Controller) {
    let Some(weights) = controller.learned() else {
        return;
    };
    match save(file, &weights) {
        Ok(()) => tracing::debug!(file = %file.display(), "checkpoint written"),
        Err(e) => tracing::error!(file = %file.display(), "checkpoint not written: {e}"),
    }
}

/// Loads a checkpoint into `controller`. Returns whether one was restored.
pub fn restore(file: &Path, controller: &mut Controller) -> bool {
    if controller.learned().is_none() || !file.exists() {
        return false;
    }
    let weights: Learned = match std::fs::read_to_string(file)
        .map_err(|e| e.to_string())
        .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
    {
        Ok(w) => w,
        Err(e) => {
            tracing::warn!(file = %file.display(), "checkpoint unreadable, starting cold: {e}");
            return false;
        }
    };
    match controller.load_learned(&weights) {
        Ok(()) => {
            tracing::info!(
                file = %file.display(),
                fwnn_rules = weights.fwnn.as_ref().map(|f| f.rules),
                asmc = weights.asmc_k_hat.is_some(),
                slip_prior = weights.slip.is_some(),
                e_i_prior = weights.e_i.is_some(),
                t_ns = weights.t_ns,
                "checkpoint restored"
            );
            true
        }
        Err(e) => {
            tracing::warn!(file = %file.display(), "checkpoint does not fit, starting cold: {e}");
            false
        }
    }
}
