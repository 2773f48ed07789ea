//! Grids: axes of values over dotted paths, their points in a fixed order, and shards.
//!
//! ```
//! use armloop_sweep::grid::{Axis, Grid, Value};
//! let g = Grid::new(vec![
//!     Axis::parse("jacobian_error.k=0:0.2:0.1").unwrap(),
//!     Axis::parse("controller.law=paper,naive").unwrap(),
//! ]);
//! assert_eq!(g.len(), 6);
//! // The last axis moves fastest.
//! assert_eq!(g.point(1), vec![Value::Num(0.0), Value::Text("naive".into())]);
//! ```
use serde::{Deserialize, Serialize};

/// One value of an axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Value {
    /// A number.
    Num(f64),
    /// Anything else (a law, a kind).
    Text(String),
}

impl core::fmt::Display for Value {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            // Shortest round-trip decimal: the CSV holds the exact value swept.
            Value::Num(x) => write!(f, "{x}"),
            Value::Text(s) => f.write_str(s),
        }
    }
}

/// A bad grid or shard, as one line naming what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GridError(pub String);

impl core::fmt::Display for GridError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for GridError {}

/// The most points one sweep may have.
pub const MAX_POINTS: usize = 10_000_000;

/// One swept parameter: a dotted path and its values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The dotted path (`controller.relaxation`).
    pub path: String,
    /// The values, in order.
    pub values: Vec<Value>,
}

impl Axis {
    /// Parses `path=start:stop:step` (a range, stop included when it falls on the grid, to a
    /// millionth of a step) or `path=a,b,c` (a list; numbers become numbers).
    ///
    /// # Errors
    /// A missing `=`, an empty path or value, a path that is not dotted identifiers, a range
    /// whose numbers do not parse, are not finite, whose step is not positive, whose stop is
    /// below its start, or that has more than [`MAX_POINTS`] values.
    pub fn parse(spec: &str) -> Result<Self, GridError> {
        Self::parse_as("--grid", spec)
    }

    /// [`Axis::parse`], with errors that name the command-line flag `flag` it came from.
    pub fn parse_as(flag: &str, spec: &str) -> Result<Self, GridError> {
        let bad = |why: String| GridError(format!("{flag} `{spec}`: {why}"));
        let (path, values) = spec
            .split_once('=')
            .ok_or_else(|| bad("expected path=start:stop:step or path=a,b,c".into()))?;
        let path = path.trim();
        if path.is_empty()
            || !path
                .split('.')
                .all(|p| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        {
            return Err(bad(format!("`{path}` is not a dotted path (a.b.c)")));
        }
        let values = values.trim();
        if values.is_empty() {
            return Err(bad("no values".into()));
        }
        let parts: Vec<&str> = values.split(':').collect();
        let values = if parts.len() == 3 {
            let num = |s: &str, what: &str| -> Result<f64, GridError> {
                let x: f64 = s
                    .trim()
                    .parse()
                    .map_err(|_| bad(format!("{what} `{s}` is not a number")))?;
                if x.is_finite() {
                    Ok(x)
                } else {
                    Err(bad(format!("{what} `{s}` is not finite")))
                }
            };
            let (a, b, step) = (
                num(parts[0], "start")?,
                num(parts[1], "stop")?,
                num(parts[2], "step")?,
            );
            if step <= 0.0 {
                return Err(bad(format!("step must be positive, got {step}")));
            }
            if b < a {
                return Err(bad(format!("stop {b} is below start {a}")));
            }
            let n = ((b - a) / step + 1e-6).floor();
            if n.is_nan() || n >= MAX_POINTS as f64 {
                return Err(bad(format!("more than {MAX_POINTS} values")));
            }
            // Each value from its index (no accumulated rounding), rounded to 12 digits so
            // that 0.1 * 3 prints as 0.3.
            (0..=n as usize)
                .map(|i| {
                    let x = a + i as f64 * step;
                    Value::Num(format!("{x:.12}").parse::<f64>().unwrap_or(x))
                })
                .collect()
        } else if parts.len() == 1 {
            let mut v = Vec::new();
            for item in values.split(',') {
                let item = item.trim();
                if item.is_empty() {
                    return Err(bad("an empty value in the list".into()));
                }
                v.push(match item.parse::<f64>() {
                    Ok(x) if x.is_finite() => Value::Num(x),
                    Ok(_) => return Err(bad(format!("`{item}` is not finite"))),
                    Err(_) => Value::Text(item.to_string()),
                });
            }
            v
        } else {
            return Err(bad("a range is start:stop:step".into()));
        };
        Ok(Self {
            path: path.to_string(),
            values,
        })
    }
}

/// The axes of a sweep; its points are the product, the last axis fastest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// The axes.
    pub axes: Vec<Axis>,
}

impl Grid {
    /// The grid of `axes`.
    pub fn new(axes: Vec<Axis>) -> Self {
        Self { axes }
    }

    /// Checks that no path is swept twice and that the product is at most [`MAX_POINTS`].
    ///
    /// # Errors
    /// The first duplicated path, or a product too large.
    pub fn validate(&self) -> Result<(), GridError> {
        for (i, a) in self.axes.iter().enumerate() {
            if self.axes[..i].iter().any(|b| b.path == a.path) {
                return Err(GridError(format!("--grid: `{}` is swept twice", a.path)));
            }
        }
        let mut n: usize = 1;
        for a in &self.axes {
            n = n
                .checked_mul(a.values.len())
                .filter(|n| *n <= MAX_POINTS)
                .ok_or_else(|| GridError(format!("--grid: more than {MAX_POINTS} points")))?;
        }
        Ok(())
    }

    /// Points in the grid.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Whether the grid has no points (an axis without values).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values of point `i` (0 ≤ i < len), one per axis.
    pub fn point(&self, mut i: usize) -> Vec<Value> {
        let mut v = vec![Value::Num(0.0); self.axes.len()];
        for (j, a) in self.axes.iter().enumerate().rev() {
            let n = a.values.len();
            v[j] = a.values[i % n].clone();
            i /= n;
        }
        v
    }
}

/// A deterministic slice of a grid: the points whose index is `index` modulo `count`
/// (`--shard I/N`, 0 ≤ I < N), so that N jobs of a batch scheduler cover the grid once.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N`.
    ///
    /// # Errors
    /// Not two integers, N = 0, N above [`MAX_POINTS`], or I ≥ N.
    pub fn parse(s: &str) -> Result<Self, GridError> {
        let bad = |why: &str| GridError(format!("--shard `{s}`: {why}"));
        let (i, n) = s.split_once('/').ok_or_else(|| bad("expected I/N"))?;
        let index: usize = i.trim().parse().map_err(|_| bad("I is not an integer"))?;
        let count: usize = n.trim().parse().map_err(|_| bad("N is not an integer"))?;
        if count == 0 {
            return Err(bad("N must be at least 1"));
        }
        if count > MAX_POINTS {
            return Err(bad(format!("N must be at most {MAX_POINTS}").as_str()));
        }
        if index >= count {
            return Err(bad("I must be below N (shards count from 0)"));
        }
        Ok(Self { index, count })
    }

    /// The indices of this shard in a grid of `len` points.
    pub fn indices(&self, len: usize) -> impl Iterator<Item = usize> + '_ {
        (self.index..len).step_by(self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_lists_and_their_errors() {
        let a = Axis::parse("jacobian_error.k=0:0.95:0.05").unwrap();
        assert_eq!(a.values.len(), 20);
        assert_eq!(a.values[19], Value::Num(0.95));
        assert_eq!(a.values[3], Value::Num(0.15));
        let l = Axis::parse("controller.law=paper, naive,exact").unwrap();
        assert_eq!(
            l.values,
            ["paper", "naive", "exact"].map(|s| Value::Text(s.into()))
        );
        assert_eq!(Axis::parse("a.b=1,2.5").unwrap().values[1], Value::Num(2.5));
        for (spec, needle) in [
            ("controller.k", "expected path="),
            ("=1,2", "not a dotted path"),
            ("a..b=1", "not a dotted path"),
            ("a b=1", "not a dotted path"),
            ("a=", "no values"),
            ("a=1,,2", "empty value"),
            ("a=0:1", "start:stop:step"),
            ("a=0:1:0", "step must be positive"),
            ("a=0:1:-0.1", "step must be positive"),
            ("a=1:0:0.1", "below start"),
            ("a=x:1:0.1", "start `x` is not a number"),
            ("a=0:inf:1", "not finite"),
            ("a=0:1e12:1e-3", "more than"),
            ("a=1,nan", "not finite"),
        ] {
            let e = Axis::parse(spec).unwrap_err().0;
            assert!(e.contains(needle), "{spec}: {e}");
            assert!(e.contains(spec), "{spec}: the error names the spec: {e}");
        }
    }

    #[test]
    fn points_and_shards_cover_the_grid_once() {
        let g = Grid::new(vec![
            Axis::parse("a=0:4:1").unwrap(),
            Axis::parse("b=x,y,z").unwrap(),
        ]);
        g.validate().unwrap();
        assert_eq!(g.len(), 15);
        assert_eq!(g.point(0), vec![Value::Num(0.0), Value::Text("x".into())]);
        assert_eq!(g.point(14), vec![Value::Num(4.0), Value::Text("z".into())]);
        let mut seen = [0; 15];
        for i in 0..4 {
            for j in Shard::parse(&format!("{i}/4")).unwrap().indices(15) {
                seen[j] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
        let twice = Grid::new(vec![
            Axis::parse("a=1").unwrap(),
            Axis::parse("a=2").unwrap(),
        ]);
        assert!(twice.validate().unwrap_err().0.contains("swept twice"));
        for bad in ["1", "a/2", "1/0", "2/2", "-1/2", "0/10000001"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }
}
