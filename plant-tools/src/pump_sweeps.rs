//! Appendix B grouped into its voltage sweeps (7 rows from 0 V to 5 V at fixed speed and
//! pressures), and the pick of the sweeps that best match a figure caption's conditions.

use imp_plant::identification::Measurement;

/// An operating condition that a pump map holds fixed or varies between curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Condition {
    Speed,
    DischargePressure,
    InletPressure,
}

impl Condition {
    /// rpm or MPa, as Appendix B prints them.
    fn of(self, m: &Measurement) -> f64 {
        match self {
            Condition::Speed => m.speed_rpm,
            Condition::DischargePressure => m.p_discharge_mpa,
            Condition::InletPressure => m.p_inlet_mpa,
        }
    }

    /// Sweeps whose means are closer than this belong to one set point. Appendix B's set points
    /// are 1000/1500 rpm, discharge ≈ 2, 5, 10, 20, 25 MPa and inlet ≈ 2.1, 2.5, 3.2, 3.7 MPa;
    /// within a set point the sweep means differ by less than 1 MPa and 0.1 MPa.
    fn level_gap(self) -> f64 {
        match self {
            Condition::Speed => 100.0,
            Condition::DischargePressure => 1.5,
            Condition::InletPressure => 0.2,
        }
    }

    /// The §3.2.3 reference value, to weigh mismatches in different conditions alike.
    fn scale(self) -> f64 {
        match self {
            Condition::Speed => 2500.0,
            Condition::DischargePressure => 25.0,
            Condition::InletPressure => 2.0,
        }
    }

    pub(crate) fn describe(self, value: f64) -> String {
        match self {
            Condition::Speed => format!("{value:.0} rpm"),
            Condition::DischargePressure => format!("Pd {value:.1} MPa"),
            Condition::InletPressure => format!("Pi {value:.2} MPa"),
        }
    }
}

/// Conditions a figure caption names: (condition, value in rpm or MPa).
pub(crate) type Targets = [(Condition, f64); 2];

/// One voltage sweep of Appendix B.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sweep<'a> {
    pub rows: &'a [Measurement],
}

impl<'a> Sweep<'a> {
    /// Splits the rows into sweeps; each sweep starts at a 0 V row.
    pub(crate) fn split(rows: &'a [Measurement]) -> Vec<Sweep<'a>> {
        let mut starts: Vec<usize> = (0..rows.len())
            .filter(|&i| i == 0 || rows[i].voltage_v == 0.0)
            .collect();
        starts.push(rows.len());
        starts
            .windows(2)
            .map(|w| Sweep {
                rows: &rows[w[0]..w[1]],
            })
            .collect()
    }

    /// Mean of `condition` over the rows with the valve open (at 0 V the rig cannot hold the
    /// discharge pressure, so that row would bias the mean).
    pub(crate) fn mean(&self, condition: Condition) -> f64 {
        let open: Vec<f64> = self
            .rows
            .iter()
            .filter(|m| m.voltage_v > 0.0)
            .map(|m| condition.of(m))
            .collect();
        if open.is_empty() {
            self.rows.iter().map(|m| condition.of(m)).sum::<f64>() / self.rows.len() as f64
        } else {
            open.iter().sum::<f64>() / open.len() as f64
        }
    }

    fn mismatch(&self, targets: &Targets) -> f64 {
        targets
            .iter()
            .map(|&(c, value)| (self.mean(c) - value).abs() / c.scale())
            .sum()
    }
}

/// One sweep per level of `varied`, each the sweep nearest to `targets` at that level, ordered
/// by the level.
pub(crate) fn pick<'a>(
    sweeps: &[Sweep<'a>],
    varied: Condition,
    targets: &Targets,
) -> Vec<Sweep<'a>> {
    let mut sorted = sweeps.to_vec();
    sorted.sort_by(|a, b| a.mean(varied).total_cmp(&b.mean(varied)));
    let mut levels: Vec<Vec<Sweep<'a>>> = Vec::new();
    for sweep in sorted {
        match levels.last_mut() {
            Some(level)
                if sweep.mean(varied) - level[level.len() - 1].mean(varied)
                    < varied.level_gap() =>
            {
                level.push(sweep)
            }
            _ => levels.push(vec![sweep]),
        }
    }
    levels
        .into_iter()
        .filter_map(|level| {
            level
                .into_iter()
                .min_by(|a, b| a.mismatch(targets).total_cmp(&b.mismatch(targets)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use imp_plant::identification::appendix_b;

    #[test]
    fn appendix_b_is_forty_sweeps_of_seven_rows() {
        let rows = appendix_b();
        let sweeps = Sweep::split(&rows);
        assert_eq!(sweeps.len(), 40);
        assert!(sweeps.iter().all(|s| s.rows.len() == 7));
    }

    #[test]
    fn picks_the_sweeps_nearest_the_caption() {
        // Fig. 6.7: speeds vary at 2 MPa inlet and 25 MPa discharge pressure.
        let rows = appendix_b();
        let sweeps = Sweep::split(&rows);
        let targets = [
            (Condition::InletPressure, 2.0),
            (Condition::DischargePressure, 25.0),
        ];
        let picked = pick(&sweeps, Condition::Speed, &targets);
        let speeds: Vec<f64> = picked.iter().map(|s| s.mean(Condition::Speed)).collect();
        assert_eq!(speeds, vec![1000.0, 1500.0]);
        for sweep in picked {
            assert!(sweep.mean(Condition::InletPressure) < 2.3);
            assert!(sweep.mean(Condition::DischargePressure) > 24.0);
        }
    }

    #[test]
    fn every_discharge_set_point_is_one_level() {
        // Fig. 6.14: discharge pressures vary at 2 MPa inlet pressure and (nearest) 2500 rpm.
        let rows = appendix_b();
        let sweeps = Sweep::split(&rows);
        let targets = [(Condition::InletPressure, 2.0), (Condition::Speed, 2500.0)];
        let picked = pick(&sweeps, Condition::DischargePressure, &targets);
        let pressures: Vec<f64> = picked
            .iter()
            .map(|s| s.mean(Condition::DischargePressure).round())
            .collect();
        assert_eq!(pressures, vec![1.0, 4.0, 9.0, 20.0, 25.0]);
        assert!(picked.iter().all(|s| s.mean(Condition::Speed) == 1500.0));
    }
}
