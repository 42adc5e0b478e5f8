//! Bistatic mirror-image geometry: a reflecting plane perpendicular to x at distance `d`.
//!
//! The transmitter mirrored in the plane `x = d` is `tx' = (2d - tx_x, tx_y, tx_z)`, so the
//! reflected path length is `L(d) = |tx' - rx|`.

use crate::{check_finite, CoreResult};

/// Transmitter/receiver pair with the precomputed constants of `L(d)` and its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// `tx_x + rx_x`.
    sum_x_m: f64,
    /// `b^2 = (tx_y - rx_y)^2 + (tx_z - rx_z)^2`.
    b2_m2: f64,
    /// `|tx - rx|`.
    direct_m: f64,
}

impl Geometry {
    /// Antenna positions in metres; must be finite.
    pub fn new(tx_position_m: [f64; 3], rx_position_m: [f64; 3]) -> CoreResult<Self> {
        for &x in &tx_position_m {
            check_finite("tx_position_m", x)?;
        }
        for &x in &rx_position_m {
            check_finite("rx_position_m", x)?;
        }
        let [tx, ty, tz] = tx_position_m;
        let [rx, ry, rz] = rx_position_m;
        let b2 = (ty - ry).powi(2) + (tz - rz).powi(2);
        Ok(Self {
            sum_x_m: tx + rx,
            b2_m2: b2,
            // |tx - rx|
            direct_m: ((tx - rx).powi(2) + b2).sqrt(),
        })
    }

    /// Direct (LOS) path `|tx - rx|`, m.
    pub fn direct_path_m(&self) -> f64 {
        self.direct_m
    }

    /// `L(d) = sqrt((2d - tx_x - rx_x)^2 + b^2)`.
    #[inline(always)]
    pub fn path_m(&self, distance_m: f64) -> f64 {
        let x = 2.0 * distance_m - self.sum_x_m;
        (x * x + self.b2_m2).sqrt()
    }

    /// `d(L) = (tx_x + rx_x + sqrt(max(L^2 - b^2, 0))) / 2`.
    #[inline(always)]
    pub fn distance_m(&self, path_m: f64) -> f64 {
        (self.sum_x_m + (path_m * path_m - self.b2_m2).max(0.0).sqrt()) / 2.0
    }

    /// `dL/dd = 2 (2d - tx_x - rx_x) / L(d)` (about 2).
    #[inline]
    pub fn path_derivative(&self, distance_m: f64) -> f64 {
        2.0 * (2.0 * distance_m - self.sum_x_m) / self.path_m(distance_m)
    }
}

/// `L(d)` for each distance.
pub fn bistatic_path_m(distance_m: &[f64], geometry: &Geometry) -> Vec<f64> {
    distance_m.iter().map(|&d| geometry.path_m(d)).collect()
}

/// `d(L)` for each path length.
pub fn distance_from_path_m(path_m: &[f64], geometry: &Geometry) -> Vec<f64> {
    path_m.iter().map(|&l| geometry.distance_m(l)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rover() -> Geometry {
        Geometry::new([0.186, 0.0, 0.181], [0.0, 0.0, 0.0]).unwrap()
    }

    #[test]
    fn round_trip_distance_path_distance() {
        let g = rover();
        for &d in &[0.3, 1.29, 2.0, 3.7, 5.65, 12.0] {
            let l = g.path_m(d);
            assert!((g.distance_m(l) - d).abs() < 1e-12, "d = {d}");
        }
        let g2 = Geometry::new([0.1, -0.2, 0.3], [-0.05, 0.1, -0.1]).unwrap();
        for &d in &[0.5, 2.0, 4.0] {
            assert!((g2.distance_m(g2.path_m(d)) - d).abs() < 1e-12);
        }
    }

    #[test]
    fn paper_rover_numbers() {
        let g = rover();
        // baseline 18.6 cm horizontal, 18.1 cm vertical: |tx - rx| = sqrt(0.186^2 + 0.181^2)
        assert!((g.direct_path_m() - 0.259_532_271_596).abs() < 1e-9);
        // d = 1 m: L = sqrt((2 - 0.186)^2 + 0.181^2) = sqrt(3.323357)
        assert!((g.path_m(1.0) - 3.323_357f64.sqrt()).abs() < 1e-12);
        // d = 5.65 m: L = sqrt(11.114^2 + 0.181^2)
        assert!((g.path_m(5.65) - (11.114f64.powi(2) + 0.181f64.powi(2)).sqrt()).abs() < 1e-12);
        // paper: d = (dx + dz / tan(alpha)) / 2, sin(alpha) = dz / L
        let l: f64 = 6.0;
        let alpha = (0.181 / l).asin();
        let d_paper = (0.186 + 0.181 / alpha.tan()) / 2.0;
        assert!((g.distance_m(l) - d_paper).abs() < 1e-12);
        // a path shorter than b maps to the plane through the antennas' mean x
        assert!((g.distance_m(0.1) - 0.093).abs() < 1e-15);
    }

    #[test]
    fn path_changes_about_twice_the_distance() {
        let g = rover();
        for &d in &[1.0, 3.0, 5.0] {
            let h = 1e-6;
            let numeric = (g.path_m(d + h) - g.path_m(d - h)) / (2.0 * h);
            assert!((numeric - g.path_derivative(d)).abs() < 1e-6);
            assert!((g.path_derivative(d) - 2.0).abs() < 0.01, "d = {d}");
        }
    }

    #[test]
    fn non_finite_positions_are_rejected() {
        assert!(Geometry::new([f64::NAN, 0.0, 0.0], [0.0; 3]).is_err());
        assert!(Geometry::new([0.0; 3], [0.0, f64::INFINITY, 0.0]).is_err());
    }
}
