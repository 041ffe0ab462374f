//! The sweep file: a base scenario, fixed overrides, a grid and seeded random draws.
//!
//! ```toml
//! scenario = "../scenarios/regulation.toml"   # relative to the sweep file
//! seeds = [1, 2, 3]                           # optional: `sim.seed` of each run, pooled
//! [set]                                       # fixed overrides, dotted keys as in --set
//! "sim.duration_s" = 5.0
//! [grid]                                      # the Cartesian product of these lists
//! "camera.pixel_noise_px" = [0.0, 0.25, 0.5]
//! [random]                                    # optional: draws per grid point, seeded
//! draws = 10
//! seed = 0                                    # optional: seed of the draws (default 0)
//! "initial.camera_pose.xyz.0" = { uniform = [0.30, 0.40] }
//! "estimator.z_hat0_ratio" = { normal = [0.5, 0.1] }
//! ```
//!
//! One grid key is the sweep's own rather than the scenario's: `"random.scale" = [0.5, 1, 2]`
//! scales every draw's distance from the centre of its distribution (the midpoint of a
//! uniform, the mean of a normal): `x = c + scale · (x₀ − c)`. Draw `d` then points the same
//! way at every scale, only farther: random starts of growing size.
//!
//! Runs are numbered `id = (grid_point · draws + draw) · seeds + seed_index`, the grid
//! enumerated with its last key fastest. Draw `d` is the same set of values at every grid
//! point and seed (common random numbers: grid points are compared on the same starts),
//! taken from ChaCha8 stream `d` of `random.seed`, so neither shards nor worker counts
//! change any run's parameters.

use super::ordered::OrderedMap;
use super::SweepError;
use crate::scenario::Scenario;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The most runs one sweep may hold.
pub const MAX_RUNS: u64 = 10_000_000;

/// A distribution of one randomly drawn parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum Distribution {
    /// Uniform on `[a, b)`, `a < b`.
    Uniform([f64; 2]),
    /// Normal with mean `mu` and standard deviation `sigma > 0`.
    Normal([f64; 2]),
}

impl Distribution {
    /// Why the parameters are unusable, if they are.
    fn problem(&self) -> Option<String> {
        match *self {
            Distribution::Uniform([a, b]) if !(a.is_finite() && b.is_finite()) => {
                Some(format!("uniform = [{a}, {b}]: bounds must be finite"))
            }
            Distribution::Uniform([a, b]) if !(a < b) => Some(format!(
                "uniform = [{a}, {b}]: the lower bound must be below the upper bound"
            )),
            Distribution::Normal([mu, sigma]) if !(mu.is_finite() && sigma.is_finite()) => Some(
                format!("normal = [{mu}, {sigma}]: mean and sigma must be finite"),
            ),
            Distribution::Normal([mu, sigma]) if !(sigma > 0.0) => {
                Some(format!("normal = [{mu}, {sigma}]: sigma must be positive"))
            }
            _ => None,
        }
    }

    /// One value drawn from `rng`.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> f64 {
        match *self {
            Distribution::Uniform([a, b]) => a + (b - a) * rng.gen::<f64>(),
            Distribution::Normal([mu, sigma]) => {
                // Valid parameters are checked when the file is read.
                rand_distr::Normal::new(mu, sigma)
                    .map(|n| rng.sample(n))
                    .unwrap_or(mu)
            }
        }
    }

    /// The centre: the midpoint of a uniform, the mean of a normal.
    pub fn centre(&self) -> f64 {
        match *self {
            Distribution::Uniform([a, b]) => 0.5 * (a + b),
            Distribution::Normal([mu, _]) => mu,
        }
    }

    /// `x` moved `scale` times as far from the centre: `c + scale · (x − c)`.
    pub fn scaled(&self, x: f64, scale: f64) -> f64 {
        let c = self.centre();
        c + scale * (x - c)
    }
}

/// One grid axis: a key and the values it takes.
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    /// Dotted scenario key.
    pub key: String,
    /// The values, in the order written.
    pub values: Vec<toml::Value>,
}

impl GridAxis {
    /// The values as numbers when every value is a number (an axis that can be plotted).
    pub fn numeric_values(&self) -> Option<Vec<f64>> {
        self.values
            .iter()
            .map(|v| match v {
                toml::Value::Integer(i) => Some(*i as f64),
                toml::Value::Float(x) => Some(*x),
                _ => None,
            })
            .collect()
    }
}

/// A parsed sweep file.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// The sweep file (as given), named in error messages.
    pub path: PathBuf,
    /// The base scenario file, resolved against the sweep file's directory.
    pub scenario_path: PathBuf,
    /// Fixed overrides, applied first.
    pub set: Vec<(String, toml::Value)>,
    /// Grid axes; their Cartesian product gives the grid points.
    pub grid: Vec<GridAxis>,
    /// Random draws per grid point (1 without `[random]`).
    pub draws: u64,
    /// Seed of the draws' generator.
    pub random_seed: u64,
    /// Randomly drawn keys.
    pub random: Vec<(String, Distribution)>,
    /// `sim.seed` values, one run each, pooled in aggregates; empty: the scenario's seed.
    pub seeds: Vec<u64>,
}

/// The file as serde sees it.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    scenario: PathBuf,
    #[serde(default)]
    seeds: Option<Vec<u64>>,
    #[serde(default)]
    set: OrderedMap<toml::Value>,
    #[serde(default)]
    grid: Option<OrderedMap<toml::Value>>,
    #[serde(default)]
    random: Option<OrderedMap<toml::Value>>,
}

/// The grid key that scales the random draws about their centres.
pub const SCALE_KEY: &str = "random.scale";

/// The key `sim.seed`, set from `seeds`.
pub const SEED_KEY: &str = "sim.seed";

/// One run of a sweep: its id and the overrides that make its scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// Run id.
    pub id: u64,
    /// Index of its grid point (grid enumeration order).
    pub grid_point: u64,
    /// `(column, cell)` of every varied parameter, in column order.
    pub params: Vec<(String, String)>,
    /// `key=value` overrides applied to the base scenario, in order.
    pub overrides: Vec<String>,
}

impl SweepSpec {
    /// Read and parse a sweep file (the base scenario is not read here).
    pub fn from_file(path: impl AsRef<Path>) -> Result<SweepSpec, SweepError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        SweepSpec::from_str(&text, path)
    }

    /// Parse sweep text; `path` names it and anchors the relative scenario path.
    pub fn from_str(text: &str, path: &Path) -> Result<SweepSpec, SweepError> {
        let raw: RawSweep = toml::from_str(text).map_err(|source| SweepError::Parse {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |key: &str, reason: String| SweepError::Key {
            path: path.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let grid = parse_grid(raw.grid, &bad)?;
        let (draws, random_seed, random) = parse_random(raw.random, &bad)?;
        let seeds = raw.seeds.unwrap_or_default();
        if seeds.is_empty() && text_has_key(text, "seeds") {
            return Err(bad("seeds", "the list is empty".into()));
        }
        if let Some((i, s)) = seeds
            .iter()
            .enumerate()
            .find(|(i, s)| seeds[..*i].contains(s))
        {
            return Err(bad(
                "seeds",
                format!("seed {s} is listed twice (entry {i})"),
            ));
        }
        let spec = SweepSpec {
            path: path.to_path_buf(),
            scenario_path: match path.parent() {
                Some(dir) => Scenario::resolve_path(dir, &raw.scenario),
                None => raw.scenario,
            },
            set: raw.set.0,
            grid,
            draws,
            random_seed,
            random,
            seeds,
        };
        spec.check_keys_unique()?;
        spec.check_scale()?;
        spec.total_runs()?;
        Ok(spec)
    }

    fn key_error(&self, key: &str, reason: impl Into<String>) -> SweepError {
        SweepError::Key {
            path: self.path.clone(),
            key: key.to_string(),
            reason: reason.into(),
        }
    }

    /// Every key is varied (or fixed) in one place only.
    fn check_keys_unique(&self) -> Result<(), SweepError> {
        let mut seen: Vec<(&str, &str)> = Vec::new();
        let keys = self
            .set
            .iter()
            .map(|(k, _)| (k.as_str(), "[set]"))
            .chain(self.grid.iter().map(|a| (a.key.as_str(), "[grid]")))
            .chain(self.random.iter().map(|(k, _)| (k.as_str(), "[random]")))
            .chain((!self.seeds.is_empty()).then_some((SEED_KEY, "seeds")));
        for (key, section) in keys {
            if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
                return Err(self.key_error(key, format!("given in both {first} and {section}")));
            }
            seen.push((key, section));
        }
        Ok(())
    }

    /// `random.scale` values are numbers ≥ 0, and there is something to scale.
    fn check_scale(&self) -> Result<(), SweepError> {
        let Some(axis) = self.grid.iter().find(|a| a.key == SCALE_KEY) else {
            return Ok(());
        };
        if self.random.is_empty() {
            return Err(self.key_error(SCALE_KEY, "scales the [random] draws, but there are none"));
        }
        match axis.numeric_values() {
            Some(v) if v.iter().all(|x| x.is_finite() && *x >= 0.0) => Ok(()),
            _ => Err(self.key_error(SCALE_KEY, "values must be finite numbers ≥ 0")),
        }
    }

    /// Number of grid points (1 without a grid).
    pub fn grid_points(&self) -> u64 {
        self.grid
            .iter()
            .map(|a| a.values.len() as u64)
            .product::<u64>()
    }

    fn seed_count(&self) -> u64 {
        self.seeds.len().max(1) as u64
    }

    /// Number of runs: grid points × draws × seeds.
    pub fn total_runs(&self) -> Result<u64, SweepError> {
        let n = self
            .grid
            .iter()
            .try_fold(1u64, |n, a| n.checked_mul(a.values.len() as u64))
            .and_then(|n| n.checked_mul(self.draws))
            .and_then(|n| n.checked_mul(self.seed_count()));
        let grid_points = self
            .grid
            .iter()
            .fold(1u64, |n, a| n.saturating_mul(a.values.len() as u64));
        match n {
            Some(n) if n <= MAX_RUNS => Ok(n),
            _ => Err(self.key_error(
                "grid",
                format!(
                    "the sweep has more than {MAX_RUNS} runs (grid points × random.draws × seeds = {grid_points} × {} × {})",
                    self.draws,
                    self.seed_count()
                ),
            )),
        }
    }

    /// The grid point a run belongs to.
    pub fn grid_point_of(&self, id: u64) -> u64 {
        id / (self.draws * self.seed_count())
    }

    /// Value indices of a grid point, one per axis (the last axis fastest).
    pub fn grid_indices(&self, grid_point: u64) -> Vec<usize> {
        let mut rest = grid_point;
        let mut out = vec![0; self.grid.len()];
        for (slot, axis) in out.iter_mut().zip(&self.grid).rev() {
            let n = axis.values.len() as u64;
            *slot = (rest % n) as usize;
            rest /= n;
        }
        out
    }

    /// Names of the parameter columns: grid keys, random keys, then `sim.seed` with seeds.
    pub fn param_columns(&self) -> Vec<String> {
        let mut cols: Vec<String> = self.grid.iter().map(|a| a.key.clone()).collect();
        cols.extend(self.random.iter().map(|(k, _)| k.clone()));
        if !self.seeds.is_empty() {
            cols.push(SEED_KEY.to_string());
        }
        cols
    }

    /// The grid cells of a grid point, one per axis, as they appear in the run table.
    pub fn grid_cells(&self, grid_point: u64) -> Vec<String> {
        self.grid
            .iter()
            .zip(self.grid_indices(grid_point))
            .map(|(a, i)| cell(&a.values[i]))
            .collect()
    }

    /// The `random.scale` of a grid point (1 without that axis).
    pub fn scale_of(&self, grid_point: u64) -> f64 {
        self.grid
            .iter()
            .zip(self.grid_indices(grid_point))
            .find(|(a, _)| a.key == SCALE_KEY)
            .and_then(|(a, i)| a.numeric_values().map(|v| v[i]))
            .unwrap_or(1.0)
    }

    /// The values drawn for draw `draw` (at scale 1), one per random key.
    pub fn draw_values(&self, draw: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.random_seed);
        rng.set_stream(draw);
        self.random
            .iter()
            .map(|(_, d)| d.sample(&mut rng))
            .collect()
    }

    /// The plan of run `id` (`id < total_runs`).
    pub fn plan(&self, id: u64) -> RunPlan {
        let per_point = self.draws * self.seed_count();
        let grid_point = id / per_point;
        let draw = (id % per_point) / self.seed_count();
        let seed_index = (id % self.seed_count()) as usize;
        let mut varied: Vec<(String, toml::Value)> = self
            .grid
            .iter()
            .zip(self.grid_indices(grid_point))
            .map(|(a, i)| (a.key.clone(), a.values[i].clone()))
            .collect();
        let scale = self.scale_of(grid_point);
        let drawn = self.draw_values(draw);
        varied.extend(
            self.random
                .iter()
                .zip(drawn)
                .map(|((k, d), x)| (k.clone(), toml::Value::Float(d.scaled(x, scale)))),
        );
        if let Some(&seed) = self.seeds.get(seed_index) {
            varied.push((SEED_KEY.to_string(), seed_value(seed)));
        }
        let overrides = self
            .set
            .iter()
            .chain(&varied)
            .filter(|(k, _)| k != SCALE_KEY)
            .map(|(k, v)| assignment(k, v))
            .collect();
        RunPlan {
            id,
            grid_point,
            params: varied.iter().map(|(k, v)| (k.clone(), cell(v))).collect(),
            overrides,
        }
    }

    /// Load the base scenario and check every key the sweep sets or varies against it,
    /// before any run: each `[set]` key, then the random keys at the centres of their
    /// distributions, then each grid value on that centred scenario. Errors name the sweep
    /// file and the key. (A drawn value away from the centre can still make a run invalid,
    /// e.g. a start with the target out of view: that run is recorded as failed.)
    pub fn load_and_check(&self) -> Result<Scenario, SweepError> {
        let mut base =
            Scenario::from_file(&self.scenario_path).map_err(|source| SweepError::Scenario {
                path: self.path.clone(),
                key: "scenario".into(),
                source: Box::new(source),
            })?;
        let dir = base.default_base_dir();
        let fail = |key: &str, source| SweepError::Scenario {
            path: self.path.clone(),
            key: key.to_string(),
            source: Box::new(source),
        };
        for (key, value) in &self.set {
            base.apply_overrides(&[assignment(key, value)])
                .map_err(|e| fail(key, e))?;
        }
        base.validate(&dir).map_err(|e| fail("set", e))?;
        let mut centred = base.clone();
        for (key, d) in &self.random {
            centred
                .apply_overrides(&[assignment(key, &toml::Value::Float(d.centre()))])
                .map_err(|e| fail(key, e))?;
        }
        let random_keys: Vec<&str> = self.random.iter().map(|(k, _)| k.as_str()).collect();
        centred
            .validate(&dir)
            .map_err(|e| fail(&random_keys.join("`, `"), e))?;
        for axis in self.grid.iter().filter(|a| a.key != SCALE_KEY) {
            for v in &axis.values {
                let mut s = centred.clone();
                s.apply_overrides(&[assignment(&axis.key, v)])
                    .and_then(|_| s.validate(&dir))
                    .map_err(|e| fail(&axis.key, e))?;
            }
        }
        for &seed in &self.seeds {
            let mut s = centred.clone();
            s.apply_overrides(&[assignment(SEED_KEY, &seed_value(seed))])
                .map_err(|e| fail(SEED_KEY, e))?;
        }
        Ok(base)
    }

    /// The sweep as TOML without its `scenario` line, written the same way for equal
    /// sweeps whatever their layout and comments: what a sweep folder records to tell its
    /// own sweep from another, and parses back to the same sweep.
    pub fn canonical_toml(&self) -> String {
        let key = |k: &str| toml::Value::String(k.to_string()).to_string();
        let mut s = String::new();
        if !self.seeds.is_empty() {
            let seeds: Vec<String> = self.seeds.iter().map(u64::to_string).collect();
            s.push_str(&format!("seeds = [{}]\n", seeds.join(", ")));
        }
        if !self.set.is_empty() {
            s.push_str("[set]\n");
            for (k, v) in &self.set {
                s.push_str(&format!("{} = {v}\n", key(k)));
            }
        }
        if !self.grid.is_empty() {
            s.push_str("[grid]\n");
            for a in &self.grid {
                s.push_str(&format!(
                    "{} = {}\n",
                    key(&a.key),
                    toml::Value::Array(a.values.clone())
                ));
            }
        }
        if !self.random.is_empty() {
            s.push_str(&format!(
                "[random]\ndraws = {}\nseed = {}\n",
                self.draws, self.random_seed
            ));
            for (k, d) in &self.random {
                let (name, [p, q]) = match d {
                    Distribution::Uniform(v) => ("uniform", v),
                    Distribution::Normal(v) => ("normal", v),
                };
                let (p, q) = (toml::Value::Float(*p), toml::Value::Float(*q));
                s.push_str(&format!("{} = {{ {name} = [{p}, {q}] }}\n", key(k)));
            }
        }
        s
    }

    /// The sweep of [`SweepSpec::canonical_toml`] text on `scenario_path`; `path` names it.
    pub fn from_canonical(
        text: &str,
        scenario_path: &Path,
        path: &Path,
    ) -> Result<SweepSpec, SweepError> {
        let scenario = toml::Value::String(scenario_path.display().to_string());
        let mut spec = SweepSpec::from_str(&format!("scenario = {scenario}\n{text}"), path)?;
        spec.scenario_path = scenario_path.to_path_buf();
        Ok(spec)
    }

    /// The overrides of a run that are not `[set]` (the base from
    /// [`SweepSpec::load_and_check`] has those applied).
    pub fn varied_overrides<'a>(&self, plan: &'a RunPlan) -> &'a [String] {
        &plan.overrides[self.set.len()..]
    }
}

/// `key=value` with the value written as TOML (strings quoted), as `--set` takes it.
fn assignment(key: &str, value: &toml::Value) -> String {
    format!("{key}={value}")
}

fn seed_value(seed: u64) -> toml::Value {
    // `seeds` came from TOML integers, so they fit an i64.
    toml::Value::Integer(i64::try_from(seed).unwrap_or(i64::MAX))
}

/// A value as a table cell: strings bare, everything else as TOML.
pub fn cell(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Whether `key = ...` appears at the top level of the text (an empty list deserialises to
/// the same thing as a missing key once defaulted).
fn text_has_key(text: &str, key: &str) -> bool {
    toml::from_str::<toml::Table>(text)
        .map(|t| t.contains_key(key))
        .unwrap_or(false)
}

fn parse_grid(
    grid: Option<OrderedMap<toml::Value>>,
    bad: &dyn Fn(&str, String) -> SweepError,
) -> Result<Vec<GridAxis>, SweepError> {
    let Some(grid) = grid else {
        return Ok(Vec::new());
    };
    if grid.0.is_empty() {
        return Err(bad("grid", "the [grid] table has no keys".into()));
    }
    grid.0
        .into_iter()
        .map(|(key, value)| match value {
            toml::Value::Array(values) if values.is_empty() => {
                Err(bad(&key, "the grid list is empty".into()))
            }
            toml::Value::Array(values) => {
                if let Some(i) = (1..values.len()).find(|&i| values[..i].contains(&values[i])) {
                    return Err(bad(&key, format!("value {} is listed twice", values[i])));
                }
                Ok(GridAxis { key, values })
            }
            toml::Value::Table(_) => Err(bad(
                &key,
                "expected a list of values (write dotted keys in quotes: \"camera.rate_hz\" = [30, 60])"
                    .into(),
            )),
            other => Err(bad(
                &key,
                format!("expected a list of values, found {}", other.type_str()),
            )),
        })
        .collect()
}

type RandomSection = (u64, u64, Vec<(String, Distribution)>);

fn parse_random(
    random: Option<OrderedMap<toml::Value>>,
    bad: &dyn Fn(&str, String) -> SweepError,
) -> Result<RandomSection, SweepError> {
    let Some(random) = random else {
        return Ok((1, 0, Vec::new()));
    };
    let mut draws = None;
    let mut seed = 0;
    let mut keys = Vec::new();
    for (key, value) in random.0 {
        match key.as_str() {
            "draws" => match value {
                toml::Value::Integer(n) if n >= 1 => draws = Some(n as u64),
                other => {
                    return Err(bad(
                        "random.draws",
                        format!("must be an integer ≥ 1, not {other}"),
                    ))
                }
            },
            "seed" => match value {
                toml::Value::Integer(n) if n >= 0 => seed = n as u64,
                other => {
                    return Err(bad(
                        "random.seed",
                        format!("must be an integer ≥ 0, not {other}"),
                    ))
                }
            },
            _ => {
                let d: Distribution = value.clone().try_into().map_err(|e: toml::de::Error| {
                    bad(
                        &key,
                        format!(
                            "{value} is not a distribution ({}); write {{ uniform = [a, b] }} or {{ normal = [mu, sigma] }}",
                            e.message().trim()
                        ),
                    )
                })?;
                if let Some(p) = d.problem() {
                    return Err(bad(&key, p));
                }
                keys.push((key, d));
            }
        }
    }
    let draws = draws.ok_or_else(|| bad("random.draws", "[random] needs `draws`".into()))?;
    if keys.is_empty() {
        return Err(bad("random", "[random] names no key to draw".into()));
    }
    Ok((draws, seed, keys))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> Result<SweepSpec, SweepError> {
        SweepSpec::from_str(text, Path::new("studies/t.toml"))
    }

    const TEXT: &str = r#"
scenario = "../scenarios/regulation.toml"
seeds = [7, 8]
[set]
"sim.duration_s" = 2.0
[grid]
"camera.pixel_noise_px" = [0.0, 0.5, 1.0]
"target.pattern" = ["four-dots", "grid3x3"]
[random]
draws = 2
"estimator.z_hat0_ratio" = { normal = [0.5, 0.1] }
"initial.camera_pose.xyz.0" = { uniform = [0.30, 0.40] }
"#;

    #[test]
    fn ids_enumerate_grid_draws_and_seeds() {
        let s = spec(TEXT).unwrap();
        assert_eq!(
            s.scenario_path,
            Path::new("studies/../scenarios/regulation.toml")
        );
        assert_eq!(s.total_runs().unwrap(), 3 * 2 * 2 * 2);
        assert_eq!(
            s.param_columns(),
            [
                "camera.pixel_noise_px",
                "target.pattern",
                "estimator.z_hat0_ratio",
                "initial.camera_pose.xyz.0",
                "sim.seed"
            ]
        );
        // id = (grid_point * draws + draw) * seeds + seed_index, last grid axis fastest.
        let p = s.plan(13);
        assert_eq!(p.grid_point, 3);
        assert_eq!(s.grid_cells(3), ["0.5", "grid3x3"]);
        assert_eq!(p.params[0], ("camera.pixel_noise_px".into(), "0.5".into()));
        assert_eq!(p.params[4], ("sim.seed".into(), "8".into()));
        assert_eq!(p.overrides[0], "sim.duration_s=2.0");
        assert_eq!(p.overrides[2], "target.pattern=\"grid3x3\"");
        // Draw 0 of run 13 (13 = (3·2 + 0)·2 + 1) equals draw 0 of every grid point.
        assert_eq!(p.params[2], s.plan(1).params[2]);
        assert_eq!(p.params[3], s.plan(0).params[3]);
        assert_ne!(s.plan(2).params[2], s.plan(0).params[2]);
    }

    #[test]
    fn draws_follow_their_distributions() {
        let s = spec(
            "scenario = \"x.toml\"\n[random]\ndraws = 4000\nseed = 3\n\"a.u\" = { uniform = [0.3, 0.4] }\n\"a.n\" = { normal = [0.5, 0.1] }\n",
        )
        .unwrap();
        let v: Vec<Vec<f64>> = (0..4000).map(|d| s.draw_values(d)).collect();
        assert!(v.iter().all(|x| (0.3..0.4).contains(&x[0])));
        let n = v.len() as f64;
        let mean_u = v.iter().map(|x| x[0]).sum::<f64>() / n;
        let mean_n = v.iter().map(|x| x[1]).sum::<f64>() / n;
        let sd_n = (v.iter().map(|x| (x[1] - mean_n).powi(2)).sum::<f64>() / n).sqrt();
        // Standard errors: 0.1/sqrt(12 n) ≈ 4.6e-4 and 0.1/sqrt(n) ≈ 1.6e-3.
        assert!((mean_u - 0.35).abs() < 2e-3, "{mean_u}");
        assert!((mean_n - 0.5).abs() < 6e-3, "{mean_n}");
        assert!((sd_n - 0.1).abs() < 6e-3, "{sd_n}");
        // Same seed, same draws; another seed, others.
        assert_eq!(s.draw_values(17), s.clone().draw_values(17));
        let mut other = s.clone();
        other.random_seed = 4;
        assert_ne!(other.draw_values(17), s.draw_values(17));
    }

    #[test]
    fn random_scale_moves_draws_away_from_the_centre() {
        let s = spec(
            "scenario = \"x.toml\"\n[grid]\n\"random.scale\" = [0, 1, 2.5]\n[random]\ndraws = 3\n\"a.u\" = { uniform = [0.3, 0.4] }\n\"a.n\" = { normal = [-1, 0.1] }\n",
        )
        .unwrap();
        assert_eq!(s.total_runs().unwrap(), 9);
        for draw in 0..3 {
            let x = s.draw_values(draw);
            let at = |point: u64| -> Vec<f64> {
                let p = s.plan(point * 3 + draw);
                assert_eq!(p.params[0].0, SCALE_KEY);
                // The scale is a column, never an override.
                assert!(p.overrides.iter().all(|o| !o.starts_with(SCALE_KEY)));
                assert_eq!(p.overrides.len(), 2);
                p.params[1..]
                    .iter()
                    .map(|(_, v)| v.parse().unwrap())
                    .collect()
            };
            assert_eq!(at(0), [0.35, -1.0]);
            assert_eq!(at(1), x);
            let far = at(2);
            assert!((far[0] - (0.35 + 2.5 * (x[0] - 0.35))).abs() < 1e-15);
            assert!((far[1] - (-1.0 + 2.5 * (x[1] + 1.0))).abs() < 1e-15);
        }
        let e = err("scenario = \"x.toml\"\n[grid]\n\"random.scale\" = [1, 2]\n");
        assert!(e.contains("random.scale") && e.contains("no"), "{e}");
        let e = err("scenario = \"x.toml\"\n[grid]\n\"random.scale\" = [-1]\n[random]\ndraws = 1\n\"a.u\" = { uniform = [0, 1] }\n");
        assert!(e.contains("random.scale") && e.contains("≥ 0"), "{e}");
    }

    #[test]
    fn the_canonical_form_parses_back_to_the_same_sweep() {
        let text = format!(
            "{TEXT}\"sim.physics_rate_hz\" = {{ uniform = [1e-7, {}] }}\n",
            0.1 + 0.2
        );
        let text = text.replace("seeds = [7, 8]", "seeds = [7, 8] # two\n");
        let a = spec(&text).unwrap();
        let c = a.canonical_toml();
        let b = SweepSpec::from_canonical(&c, &a.scenario_path, &a.path).unwrap();
        assert_eq!(a, b);
        assert_eq!(b.canonical_toml(), c);
        assert!(!c.contains("two") && !c.contains("scenario"), "{c}");
        let bare = spec("scenario = \"x.toml\"\n").unwrap();
        assert_eq!(bare.canonical_toml(), "");
    }

    fn err(text: &str) -> String {
        spec(text).unwrap_err().to_string()
    }

    #[test]
    fn bad_files_name_the_key() {
        let e = err("scenario = \"x.toml\"\nsed = 1\n");
        assert!(e.contains("studies/t.toml") && e.contains("sed"), "{e}");
        let e = err("scenario = \"x.toml\"\n[grid]\n\"camera.fx\" = []\n");
        assert!(e.contains("camera.fx") && e.contains("empty"), "{e}");
        let e = err("scenario = \"x.toml\"\n[grid]\n");
        assert!(e.contains("grid") && e.contains("no keys"), "{e}");
        let e = err("scenario = \"x.toml\"\n[grid]\ncamera.fx = [1]\n");
        assert!(e.contains("`camera`") && e.contains("quotes"), "{e}");
        let e = err("scenario = \"x.toml\"\n[random]\ndraws = 2\n\"a.b\" = { uniform = [1, 0] }\n");
        assert!(e.contains("a.b") && e.contains("lower bound"), "{e}");
        let e = err("scenario = \"x.toml\"\n[random]\ndraws = 2\n\"a.b\" = { normal = [1, -1] }\n");
        assert!(e.contains("a.b") && e.contains("sigma"), "{e}");
        let e = err("scenario = \"x.toml\"\n[random]\ndraws = 2\n\"a.b\" = { gauss = [1, 1] }\n");
        assert!(e.contains("a.b") && e.contains("uniform"), "{e}");
        let e = err("scenario = \"x.toml\"\n[random]\n\"a.b\" = { uniform = [0, 1] }\n");
        assert!(e.contains("random.draws"), "{e}");
        let e = err("scenario = \"x.toml\"\n[random]\ndraws = 0\n\"a.b\" = { uniform = [0, 1] }\n");
        assert!(e.contains("random.draws"), "{e}");
        let e = err("scenario = \"x.toml\"\n[set]\n\"a.b\" = 1\n[grid]\n\"a.b\" = [1, 2]\n");
        assert!(e.contains("a.b") && e.contains("[set]"), "{e}");
        let e = err("scenario = \"x.toml\"\nseeds = [1]\n[grid]\n\"sim.seed\" = [1, 2]\n");
        assert!(e.contains("sim.seed"), "{e}");
        let e = err("scenario = \"x.toml\"\nseeds = [1, 1]\n");
        assert!(e.contains("seeds") && e.contains("twice"), "{e}");
        let e = err("scenario = \"x.toml\"\nseeds = []\n");
        assert!(e.contains("seeds") && e.contains("empty"), "{e}");
        let e = err("scenario = \"x.toml\"\n[grid]\n\"a.b\" = [1, 2, 1]\n");
        assert!(e.contains("a.b") && e.contains("twice"), "{e}");
    }
}
