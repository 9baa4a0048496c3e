//! A sweep file: one base scenario, the controllers to compare, and what varies between runs
//! — a grid (every combination of listed values) and Monte-Carlo draws (values drawn
//! uniformly from ranges, and optionally a fresh noise seed per draw). Values are set at
//! dotted paths into the scenario document, so anything a scenario says can vary: seeds,
//! slip segments (`plant.slip.left.0.value`), robot parameter errors
//! (`plant.wheels.radius_scale`), the control rate (`plant.dt_s`), controller gains
//! (`controller.fwnn.rules`).
//!
//! ```toml
//! name = "circle-campaign"
//! scenario = "../scenarios/paper-circle-slip.toml"   # relative to this file
//! controllers = ["fwnn-smo", "fwnn", "asmc"]
//! draws = 100           # Monte-Carlo draws per grid point (default 1)
//! seed = 1              # of the draws
//! vary_noise_seed = true  # plant.seed = seed + draw
//! [set]                 # fixed in every run, before the axes
//! "plant.wheels.radius_scale" = [1.0, 1.0]
//! [grid]
//! "plant.dt_s" = [0.001, 0.002]
//! [random]
//! "plant.slip.left.0.value" = [0.1, 0.5]        # uniform in [lo, hi]
//! "plant.wheels.radius_scale.1" = [0.97, 1.03]  # an element of an array set above
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use wmr_control::ControllerKind;

/// A sweep file as written.
#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: String,
    scenario: PathBuf,
    controllers: Vec<String>,
    #[serde(default = "one")]
    draws: u64,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    vary_noise_seed: bool,
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
    #[serde(default)]
    grid: BTreeMap<String, Vec<toml::Value>>,
    #[serde(default)]
    random: BTreeMap<String, [f64; 2]>,
}

fn one() -> u64 {
    1
}

/// A loaded sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// Name (in the summary).
    pub name: String,
    /// The base scenario file (resolved against the sweep file's directory).
    pub scenario: PathBuf,
    /// The controllers, each run on every parameter set.
    pub controllers: Vec<ControllerKind>,
    /// Monte-Carlo draws per grid point.
    pub draws: u64,
    /// Seed of the draws.
    pub seed: u64,
    /// Whether each draw sets `plant.seed = seed + draw` (sensor noise, link losses).
    pub vary_noise_seed: bool,
    /// Fixed values set in every run, before the axes: path → value.
    pub set: Vec<(String, toml::Value)>,
    /// Grid axes: path → values, in path order.
    pub grid: Vec<(String, Vec<toml::Value>)>,
    /// Random axes: path → [lo, hi], in path order.
    pub random: Vec<(String, [f64; 2])>,
}

impl SweepSpec {
    /// Loads and checks a sweep file.
    pub fn load(path: &Path) -> Result<SweepSpec, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let f: SweepFile = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let controllers = f
            .controllers
            .iter()
            .map(|c| c.parse::<ControllerKind>().map_err(|e| e.to_string()))
            .collect::<Result<Vec<_>, _>>()?;
        if controllers.is_empty() || f.draws == 0 {
            return Err("a sweep needs at least one controller and one draw".into());
        }
        for (k, v) in &f.grid {
            if v.is_empty() {
                return Err(format!("grid axis {k:?} has no value"));
            }
            // One CSV field per value: scalars only.
            if let Some(bad) = v.iter().find(|x| {
                matches!(x, toml::Value::Array(_) | toml::Value::Table(_))
                    || x.to_string().contains([',', '\n'])
            }) {
                return Err(format!("grid axis {k:?}: {bad} is not a plain scalar"));
            }
        }
        for (k, [lo, hi]) in &f.random {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err(format!("random axis {k:?}: need finite lo ≤ hi"));
            }
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        Ok(SweepSpec {
            name: f.name,
            scenario: dir.join(f.scenario),
            controllers,
            draws: f.draws,
            seed: f.seed,
            vary_noise_seed: f.vary_noise_seed,
            set: f.set.into_iter().collect(),
            grid: f.grid.into_iter().collect(),
            random: f.random.into_iter().collect(),
        })
    }

    /// Grid points (the product of the axes' lengths).
    pub fn grid_points(&self) -> u64 {
        self.grid.iter().map(|(_, v)| v.len() as u64).product()
    }

    /// Parameter sets: grid points × draws.
    pub fn parameter_sets(&self) -> u64 {
        self.grid_points() * self.draws
    }

    /// Runs: parameter sets × controllers.
    pub fn runs(&self) -> u64 {
        self.parameter_sets() * self.controllers.len() as u64
    }

    /// Names of the varied parameters, in column order: grid axes, random axes, then
    /// `plant.seed` when it varies per draw.
    pub fn axes(&self) -> Vec<String> {
        let mut a: Vec<String> = self.grid.iter().map(|(k, _)| k.clone()).collect();
        a.extend(self.random.iter().map(|(k, _)| k.clone()));
        if self.vary_noise_seed {
            a.push("plant.seed".into());
        }
        a
    }

    /// The values of parameter set `set` (`0 ≤ set < parameter_sets()`), in [`Self::axes`]
    /// order: deterministic in (`seed`, `set`), so any shard computes the same ones.
    pub fn values(&self, set: u64) -> Vec<toml::Value> {
        let (mut point, draw) = (set / self.draws, set % self.draws);
        let mut out = Vec::new();
        for (_, vals) in &self.grid {
            let n = vals.len() as u64;
            out.push(vals[(point % n) as usize].clone());
            point /= n;
        }
        for (axis, (_, [lo, hi])) in self.random.iter().enumerate() {
            let u = unit(self.seed, set, axis as u64);
            out.push(toml::Value::Float(lo + (hi - lo) * u));
        }
        if self.vary_noise_seed {
            out.push(toml::Value::Integer((self.seed + draw) as i64));
        }
        out
    }
}

/// A uniform number in [0, 1) from (seed, set, axis): splitmix64 of their mix.
fn unit(seed: u64, set: u64, axis: u64) -> f64 {
    let mut z =
        seed ^ set.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ axis.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Sets `value` at the dotted `path` in a TOML document (numeric parts index arrays);
/// tables on the way are created, arrays must exist.
pub fn set_path(doc: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = path.split('.').collect();
    let (last, init) = parts.split_last().ok_or("empty path")?;
    let mut here: &mut toml::Value = doc
        .entry(init.first().copied().unwrap_or(last).to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if init.is_empty() {
        *here = value;
        return Ok(());
    }
    for p in init.iter().skip(1).chain(std::iter::once(last)) {
        here = match here {
            toml::Value::Table(t) => t
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            toml::Value::Array(a) => {
                let i: usize = p
                    .parse()
                    .map_err(|_| format!("{path}: {p:?} indexes an array"))?;
                let n = a.len();
                a.get_mut(i)
                    .ok_or_else(|| format!("{path}: index {i} beyond {n} elements"))?
            }
            _ => return Err(format!("{path}: {p:?} is inside a value, not a table")),
        };
    }
    *here = value;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_reach_tables_and_array_elements() {
        let mut doc: toml::Table = toml::from_str(
            "[plant]\ndt_s = 0.001\n[[plant.slip.left]]\nfrom_s = 1.0\nto_s = 2.0\nvalue = 0.3\n",
        )
        .unwrap();
        set_path(&mut doc, "plant.slip.left.0.value", toml::Value::Float(0.4)).unwrap();
        set_path(&mut doc, "controller.fwnn.rules", toml::Value::Integer(3)).unwrap();
        set_path(&mut doc, "eval_from_s", toml::Value::Float(1.0)).unwrap();
        assert_eq!(
            doc["plant"]["slip"]["left"][0]["value"].as_float(),
            Some(0.4)
        );
        assert_eq!(doc["controller"]["fwnn"]["rules"].as_integer(), Some(3));
        assert_eq!(doc["eval_from_s"].as_float(), Some(1.0));
        assert!(set_path(&mut doc, "plant.slip.left.5.value", toml::Value::Float(0.1)).is_err());
        assert!(set_path(&mut doc, "plant.dt_s.x", toml::Value::Float(0.1)).is_err());
    }

    #[test]
    fn values_are_deterministic_cover_the_grid_and_stay_in_range() {
        let spec = SweepSpec {
            name: "t".into(),
            scenario: "x.toml".into(),
            controllers: vec![ControllerKind::FwnnSmo],
            draws: 50,
            seed: 9,
            vary_noise_seed: true,
            set: vec![],
            grid: vec![(
                "plant.dt_s".into(),
                vec![toml::Value::Float(0.001), toml::Value::Float(0.002)],
            )],
            random: vec![("a".into(), [0.1, 0.5])],
        };
        assert_eq!(spec.parameter_sets(), 100);
        let mut dts = std::collections::BTreeSet::new();
        for set in 0..100 {
            let v = spec.values(set);
            assert_eq!(v, spec.values(set));
            dts.insert(v[0].as_float().unwrap().to_bits());
            let a = v[1].as_float().unwrap();
            assert!((0.1..0.5).contains(&a), "{a}");
            assert_eq!(v[2].as_integer(), Some(9 + (set % 50) as i64));
        }
        assert_eq!(dts.len(), 2, "both grid values used");
        assert_ne!(spec.values(0)[1], spec.values(1)[1], "draws differ");
    }
}
