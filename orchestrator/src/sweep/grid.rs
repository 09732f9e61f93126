//! The swept parameters: `KEY=START:STOP:N` (N evenly spaced values, both ends included) or
//! `KEY=V1,V2,...`, and the grid of every combination of one or two of them.

use super::overrides::{parse_value, Override, OverrideError};
use std::str::FromStr;

/// One swept parameter and its values, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<toml::Value>,
}

/// Why a `--param` is not understood.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("--param `{text}`: {reason}")]
pub struct AxisError {
    text: String,
    reason: String,
}

impl FromStr for Axis {
    type Err = AxisError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let error = |reason: &str| AxisError {
            text: text.to_string(),
            reason: reason.to_string(),
        };
        let (key, spec) = text
            .split_once('=')
            .filter(|(key, spec)| !key.trim().is_empty() && !spec.trim().is_empty())
            .ok_or_else(|| error("expected KEY=START:STOP:N or KEY=V1,V2,..."))?;
        let values = if spec.contains(':') {
            range(spec).map_err(error)?
        } else {
            spec.split(',').map(|v| parse_value(v.trim())).collect()
        };
        if values.iter().any(|v| number(v).is_none()) {
            return Err(error("swept values must be numbers"));
        }
        Ok(Axis {
            key: key.trim().to_string(),
            values,
        })
    }
}

/// `START:STOP:N`: integers when both ends are integers and the step is whole (so integer keys
/// such as `bus.transport_delay_ticks` stay integers), floats otherwise.
fn range(spec: &str) -> Result<Vec<toml::Value>, &'static str> {
    const SYNTAX: &str = "expected START:STOP:N with numbers START, STOP and a count N ≥ 1";
    let [start, stop, count] = spec.split(':').collect::<Vec<_>>()[..] else {
        return Err(SYNTAX);
    };
    let count: usize = count.trim().parse().map_err(|_| SYNTAX)?;
    if count == 0 {
        return Err(SYNTAX);
    }
    let (start, stop) = (parse_value(start.trim()), parse_value(stop.trim()));
    let intervals = count.saturating_sub(1).max(1) as i64;
    if let (Some(a), Some(b)) = (start.as_integer(), stop.as_integer()) {
        if (b - a) % intervals == 0 {
            let step = (b - a) / intervals;
            return Ok((0..count as i64)
                .map(|i| toml::Value::Integer(a + i * step))
                .collect());
        }
    }
    let (Some(a), Some(b)) = (number(&start), number(&stop)) else {
        return Err(SYNTAX);
    };
    Ok((0..count)
        .map(|i| toml::Value::Float(tidy(a + (b - a) * i as f64 / intervals as f64)))
        .collect())
}

/// Rounds away binary noise (0.015000000000000001 → 0.015) so values print as typed.
fn tidy(x: f64) -> f64 {
    format!("{x:.12e}").parse().unwrap_or(x)
}

/// The numeric value of an integer or float.
pub fn number(value: &toml::Value) -> Option<f64> {
    value
        .as_float()
        .or_else(|| value.as_integer().map(|i| i as f64))
}

/// Every combination of the axes' values (the first axis varies slowest), as overrides.
pub fn grid(axes: &[Axis]) -> Vec<Vec<Override>> {
    axes.iter().fold(vec![Vec::new()], |points, axis| {
        points
            .iter()
            .flat_map(|point| {
                axis.values.iter().map(move |value| {
                    let mut point = point.clone();
                    point.push(Override {
                        key: axis.key.clone(),
                        value: value.clone(),
                    });
                    point
                })
            })
            .collect()
    })
}

/// A `--param` given twice would silently shadow itself.
pub fn check_distinct(axes: &[Axis], fixed: &[Override]) -> Result<(), OverrideError> {
    let mut keys: Vec<&str> = axes.iter().map(|a| a.key.as_str()).collect();
    keys.extend(fixed.iter().map(|o| o.key.as_str()));
    for (i, key) in keys.iter().enumerate() {
        if keys[..i].contains(key) {
            return Err(OverrideError::Key {
                origin: "command line".into(),
                key: key.to_string(),
                message: "given more than once (--param / --set)".into(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(text: &str) -> Vec<toml::Value> {
        text.parse::<Axis>().unwrap().values
    }

    #[test]
    fn ranges_include_both_ends() {
        let floats: Vec<f64> = values("bus.transport_delay_s=0:0.03:7")
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        assert_eq!(floats, [0.0, 0.005, 0.01, 0.015, 0.02, 0.025, 0.03]);
        assert_eq!(values("k=2.5:2.5:1"), [toml::Value::Float(2.5)]);
    }

    #[test]
    fn whole_steps_between_integers_stay_integers() {
        let ticks = values("bus.transport_delay_ticks=0:20:5");
        let expected: Vec<toml::Value> = [0, 5, 10, 15, 20].map(toml::Value::Integer).into();
        assert_eq!(ticks, expected);
        assert!(values("k=0:1:3").iter().all(|v| v.is_float()));
    }

    #[test]
    fn lists_keep_their_order() {
        let list = values("controller.kp=0.4, 0.12,1");
        assert_eq!(
            list,
            [
                toml::Value::Float(0.4),
                toml::Value::Float(0.12),
                toml::Value::Integer(1)
            ]
        );
    }

    #[test]
    fn malformed_params_are_refused() {
        for bad in [
            "nokey",
            "=1:2:3",
            "k=1:2",
            "k=1:2:0",
            "k=a:b:3",
            "k=fast,slow",
        ] {
            assert!(bad.parse::<Axis>().is_err(), "{bad}");
        }
    }

    #[test]
    fn grid_is_the_cartesian_product() {
        let axes: Vec<Axis> = ["a=1,2", "b=10,20,30"]
            .iter()
            .map(|t| t.parse().unwrap())
            .collect();
        let points = grid(&axes);
        assert_eq!(points.len(), 6);
        assert_eq!(points[1][0].to_string(), "a=1");
        assert_eq!(points[1][1].to_string(), "b=20");
        assert!(check_distinct(&axes, &["a=3".parse().unwrap()]).is_err());
        assert!(check_distinct(&axes, &[]).is_ok());
    }
}
