//! Bistatic mirror-image geometry: a reflecting plane `n . p = d` with unit normal `n` (radar
//! frame) at distance `d` along the normal from the radar origin.
//!
//! The transmitter mirrored in the plane is `tx' = tx - 2 (n . tx - d) n`, so the reflected path
//! `tx -> plane -> rx` is as long as the straight line `L(d) = |tx' - rx|` (mirror-image method;
//! by Fermat it is the shortest `|tx - p| + |p - rx|` over the points `p` of the plane).
//!
//! With `a = tx - rx` split along the normal, `a = (n . a) n + a_perp`, the image path is
//! `tx' - rx = (2d - n . (tx + rx)) n + a_perp`, so
//! `L(d) = sqrt((2d - n . (tx + rx))^2 + b^2)` with `b^2 = |a_perp|^2`: the same form as the
//! plane perpendicular to x (`n = +x`: `n . (tx + rx) = tx_x + rx_x`,
//! `b^2 = (tx_y - rx_y)^2 + (tx_z - rx_z)^2`). Only the two constants depend on the normal,
//! so the per-particle cost does not.

use nalgebra::{Point3, Unit, Vector3};

use crate::{check_finite, CoreError, CoreResult};

/// Transmitter/receiver pair and the target plane's normal, with the precomputed constants of
/// `L(d)` and its inverse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    tx_m: Point3<f64>,
    rx_m: Point3<f64>,
    normal: Unit<Vector3<f64>>,
    /// `n . (tx + rx)`.
    sum_n_m: f64,
    /// `b^2 = |a - (n . a) n|^2`, `a = tx - rx`: the squared baseline across the normal.
    b2_m2: f64,
    /// `|tx - rx|`.
    direct_m: f64,
    /// `max(n . tx, n . rx)`: planes nearer than this have an antenna beyond them.
    nearest_plane_m: f64,
}

impl Geometry {
    /// Antenna positions in metres (finite); the target plane perpendicular to x (`n = +x`).
    pub fn new(tx_position_m: [f64; 3], rx_position_m: [f64; 3]) -> CoreResult<Self> {
        Self::with_normal(tx_position_m, rx_position_m, [1.0, 0.0, 0.0])
    }

    /// Antenna positions in metres and the target plane's normal in the radar frame (finite,
    /// non-zero, any length: it is normalised; it points from the radar towards the plane).
    pub fn with_normal(
        tx_position_m: [f64; 3],
        rx_position_m: [f64; 3],
        target_normal: [f64; 3],
    ) -> CoreResult<Self> {
        for &x in &tx_position_m {
            check_finite("tx_position_m", x)?;
        }
        for &x in &rx_position_m {
            check_finite("rx_position_m", x)?;
        }
        let normal = unit_normal(target_normal)?;
        let tx = Point3::from(tx_position_m);
        let rx = Point3::from(rx_position_m);
        let a = tx - rx;
        // n . a and a_perp = a - (n . a) n (subtracting the component is exact for n = +x,
        // where |a|^2 - (n . a)^2 would round)
        let along_m = normal.dot(&a);
        let b2 = (a - normal.into_inner() * along_m).norm_squared();
        let (tx_n, rx_n) = (normal.dot(&tx.coords), normal.dot(&rx.coords));
        Ok(Self {
            tx_m: tx,
            rx_m: rx,
            normal,
            sum_n_m: normal.dot(&(tx.coords + rx.coords)),
            b2_m2: b2,
            // |tx - rx| = sqrt((n . a)^2 + |a_perp|^2)
            direct_m: (along_m * along_m + b2).sqrt(),
            nearest_plane_m: tx_n.max(rx_n),
        })
    }

    /// The target plane's unit normal (radar frame).
    pub fn normal(&self) -> Unit<Vector3<f64>> {
        self.normal
    }

    /// Direct (LOS) path `|tx - rx|`, m.
    pub fn direct_path_m(&self) -> f64 {
        self.direct_m
    }

    /// `max(n . tx, n . rx)`, m: the nearest plane distance with both antennas on the radar
    /// side (`n . tx <= d` and `n . rx <= d`).
    pub fn nearest_plane_m(&self) -> f64 {
        self.nearest_plane_m
    }

    /// Ok if the plane at `distance_m` has both antennas on the radar side (NaN: no plane,
    /// passes); an error naming `name` otherwise.
    pub fn check_plane(&self, name: &'static str, distance_m: f64) -> CoreResult<()> {
        if distance_m < self.nearest_plane_m || distance_m.is_infinite() {
            return Err(CoreError::invalid(
                name,
                format!(
                    "a finite plane distance >= {} m (max(n . tx, n . rx): both antennas on \
                     the radar side of the plane)",
                    self.nearest_plane_m
                ),
                distance_m,
            ));
        }
        Ok(())
    }

    /// The transmitter's mirror image in the plane at `distance_m`:
    /// `tx' = tx - 2 (n . tx - d) n`.
    pub fn image_of_tx(&self, distance_m: f64) -> Point3<f64> {
        let u = self.normal.dot(&self.tx_m.coords) - distance_m;
        self.tx_m - self.normal.into_inner() * (2.0 * u)
    }

    /// `|tx' - rx|` from the image point itself (the construction; [`Self::path_m`] is the
    /// same length from the precomputed constants).
    pub fn image_path_m(&self, distance_m: f64) -> f64 {
        (self.image_of_tx(distance_m) - self.rx_m).norm()
    }

    /// `L(d) = sqrt((2d - n . (tx + rx))^2 + b^2)` (for `n = +x`:
    /// `sqrt((2d - tx_x - rx_x)^2 + b^2)`, the same operations in the same order).
    #[inline(always)]
    pub fn path_m(&self, distance_m: f64) -> f64 {
        let x = 2.0 * distance_m - self.sum_n_m;
        (x * x + self.b2_m2).sqrt()
    }

    /// The exact inverse of [`Self::path_m`]: `d(L) = (n . (tx + rx) + sqrt(max(L^2 - b^2, 0)))
    /// / 2`.
    ///
    /// With `u = n . tx - d`, `|tx' - rx|^2 = |a - 2u n|^2 = L^2` is the quadratic
    /// `4u^2 - 4 (n . a) u + |a|^2 - L^2 = 0`, roots `u = ((n . a) -+ sqrt(L^2 - b^2)) / 2`
    /// (discriminant `(n . a)^2 - |a|^2 + L^2 = L^2 - b^2`), i.e.
    /// `d = (n . (tx + rx) +- sqrt(L^2 - b^2)) / 2`. We take `+`: for a real reflection
    /// (`L >= |tx - rx|`, so `sqrt(L^2 - b^2) >= |n . a|`) that root is
    /// `d >= max(n . tx, n . rx)`, the plane beyond both antennas; the other root is its mirror
    /// through the antennas' mid-plane, `d <= min(n . tx, n . rx)`, a plane with the antennas
    /// behind it, from which the radar could not receive the reflection. A path shorter than
    /// `b` (no plane gives it) maps to the mid-plane `n . (tx + rx) / 2`.
    #[inline(always)]
    pub fn distance_m(&self, path_m: f64) -> f64 {
        (self.sum_n_m + (path_m * path_m - self.b2_m2).max(0.0).sqrt()) / 2.0
    }

    /// `dL/dd = 2 (2d - n . (tx + rx)) / L(d) = 2 cos(beta)` (about 2), `beta` the angle
    /// between the image ray `tx' - rx` and the normal.
    ///
    /// From `L^2 = (2d - n . (tx + rx))^2 + b^2`: `2 L dL = 2 (2d - n . (tx + rx)) 2 dd`. The
    /// image ray is `tx' - rx = (2d - n . (tx + rx)) n + a_perp`, so its component along the
    /// normal over its length is `cos(beta)`. Moving the plane by `dd` along its normal moves the
    /// image by `2 dd n`, which lengthens the ray by its projection `2 cos(beta) dd`. Positive
    /// for every plane beyond both antennas (`2d > n . (tx + rx)`), whatever the tilt: the
    /// tilt enters only through `n . (tx + rx)` and `b`, not through a `cos(tilt)` factor (the
    /// distance is measured along the normal). The carrier phase `-2 pi L / lambda` then turns
    /// by `dphi = -(4 pi / lambda) cos(beta) dd`; the filter uses the exact difference
    /// `L(d) - L(prev_d)` rather than this slope.
    #[inline]
    pub fn path_derivative(&self, distance_m: f64) -> f64 {
        2.0 * (2.0 * distance_m - self.sum_n_m) / self.path_m(distance_m)
    }
}

/// `n / |n|` for a finite, non-zero `n` (scaled by its largest component first, so that tiny
/// or huge normals neither underflow nor overflow; multiples of +x stay exactly +x).
fn unit_normal(n: [f64; 3]) -> CoreResult<Unit<Vector3<f64>>> {
    for &x in &n {
        check_finite("target_normal", x)?;
    }
    let v = Vector3::from(n);
    let scale = v.amax();
    if scale == 0.0 {
        return Err(CoreError::invalid(
            "target_normal",
            "a non-zero vector",
            format!("{n:?}"),
        ));
    }
    Ok(Unit::new_normalize(v / scale))
}

/// `L(d)` for each distance; every finite distance must put the plane beyond both antennas
/// ([`Geometry::check_plane`]); NaN gives NaN.
pub fn bistatic_path_m(distance_m: &[f64], geometry: &Geometry) -> CoreResult<Vec<f64>> {
    for &d in distance_m {
        geometry.check_plane("distance_m", d)?;
    }
    Ok(distance_m.iter().map(|&d| geometry.path_m(d)).collect())
}

/// `d(L)` for each path length.
pub fn distance_from_path_m(path_m: &[f64], geometry: &Geometry) -> Vec<f64> {
    path_m.iter().map(|&l| geometry.distance_m(l)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn rover() -> Geometry {
        Geometry::new([0.186, 0.0, 0.181], [0.0, 0.0, 0.0]).unwrap()
    }

    /// A unit normal within `max_deg` of +x: polar angle `theta <= max_deg` (uniform on the
    /// spherical cap), azimuth uniform.
    fn random_normal(rng: &mut Xoshiro256PlusPlus, max_deg: f64) -> [f64; 3] {
        let cos_max = max_deg.to_radians().cos();
        let c = 1.0 - rng.random::<f64>() * (1.0 - cos_max);
        let s = (1.0 - c * c).sqrt();
        let phi = rng.random::<f64>() * std::f64::consts::TAU;
        [c, s * phi.cos(), s * phi.sin()]
    }

    fn random_point(rng: &mut Xoshiro256PlusPlus, half_m: f64) -> [f64; 3] {
        [(); 3].map(|_| (rng.random::<f64>() * 2.0 - 1.0) * half_m)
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
    fn plus_x_is_bit_identical_to_the_perpendicular_formulas() {
        // the formulas before the normal existed (docs/architecture.md, "Geometry")
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        for _ in 0..2000 {
            let (t, r) = (random_point(&mut rng, 0.5), random_point(&mut rng, 0.5));
            let sum_x = t[0] + r[0];
            let b2 = (t[1] - r[1]).powi(2) + (t[2] - r[2]).powi(2);
            let direct = ((t[0] - r[0]).powi(2) + b2).sqrt();
            for g in [
                Geometry::new(t, r).unwrap(),
                Geometry::with_normal(t, r, [3.5, 0.0, 0.0]).unwrap(),
            ] {
                assert_eq!(g.direct_path_m().to_bits(), direct.to_bits());
                let d = 0.6 + 10.0 * rng.random::<f64>();
                let old_l = ((2.0 * d - sum_x).powi(2) + b2).sqrt();
                assert_eq!(g.path_m(d).to_bits(), old_l.to_bits());
                let l = 20.0 * rng.random::<f64>();
                let old_d = (sum_x + (l * l - b2).max(0.0).sqrt()) / 2.0;
                assert_eq!(g.distance_m(l).to_bits(), old_d.to_bits());
                let old_slope = 2.0 * (2.0 * d - sum_x) / old_l;
                assert_eq!(g.path_derivative(d).to_bits(), old_slope.to_bits());
            }
        }
    }

    #[test]
    fn tilted_planes_match_the_image_construction_and_invert() {
        // brute-force image: reflect tx in n . p = d with plain arrays, measure |tx' - rx|
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        for _ in 0..5000 {
            let n_raw =
                random_normal(&mut rng, 60.0).map(|x| x * (0.1 + 5.0 * rng.random::<f64>()));
            let (t, r) = (random_point(&mut rng, 0.3), random_point(&mut rng, 0.3));
            let g = Geometry::with_normal(t, r, n_raw).unwrap();
            let len = n_raw.iter().map(|x| x * x).sum::<f64>().sqrt();
            let n = n_raw.map(|x| x / len);
            let dot = |p: [f64; 3], q: [f64; 3]| p[0] * q[0] + p[1] * q[1] + p[2] * q[2];
            let d = g.nearest_plane_m() + 0.05 + 10.0 * rng.random::<f64>();
            let u = dot(n, t) - d;
            let image = [0, 1, 2].map(|i| t[i] - 2.0 * u * n[i]);
            let brute = [0, 1, 2]
                .map(|i| (image[i] - r[i]).powi(2))
                .iter()
                .sum::<f64>()
                .sqrt();
            assert!((g.path_m(d) - brute).abs() < 1e-12, "d = {d}");
            assert!((g.image_path_m(d) - brute).abs() < 1e-12);
            // the inverse picks the plane beyond the antennas and round-trips
            assert!((g.distance_m(g.path_m(d)) - d).abs() < 1e-12, "d = {d}");
            // dL/dd against a central difference
            let h = 1e-5;
            let numeric = (g.path_m(d + h) - g.path_m(d - h)) / (2.0 * h);
            assert!((numeric - g.path_derivative(d)).abs() < 1e-7);
        }
    }

    #[test]
    fn the_other_root_puts_the_antennas_behind_the_plane() {
        let g = Geometry::with_normal([0.186, 0.0, 0.181], [0.0; 3], [0.9, 0.3, -0.1]).unwrap();
        let l = g.path_m(2.0);
        // the root not taken: d = (n . (tx + rx) - sqrt(L^2 - b^2)) / 2
        let other = (g.sum_n_m - (l * l - g.b2_m2).sqrt()) / 2.0;
        assert!((g.path_m(other) - l).abs() < 1e-12, "both roots give L");
        assert!(other < g.nearest_plane_m() - 0.1);
        assert!(g.distance_m(l) > g.nearest_plane_m());
    }

    #[test]
    fn the_direct_path_maps_to_the_nearest_plane_for_any_normal() {
        // the observable interval starts at d(|tx - rx|) (the ranger's d_min): with
        // |a|^2 - b^2 = (n . a)^2 it is (n . (tx + rx) + |n . a|) / 2 = max(n . tx, n . rx),
        // the nearest plane with both antennas on the radar side; the direct path does not
        // depend on the normal
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(16);
        for _ in 0..2000 {
            let n = random_normal(&mut rng, 60.0);
            let (t, r) = (random_point(&mut rng, 0.3), random_point(&mut rng, 0.3));
            let g = Geometry::with_normal(t, r, n).unwrap();
            let direct = [0, 1, 2]
                .map(|i| (t[i] - r[i]).powi(2))
                .iter()
                .sum::<f64>()
                .sqrt();
            assert!((g.direct_path_m() - direct).abs() < 1e-15);
            let d_min = g.distance_m(g.direct_path_m());
            assert!((d_min - g.nearest_plane_m()).abs() < 1e-7, "{d_min}");
            assert!((g.path_m(g.nearest_plane_m()) - direct).abs() < 1e-12);
        }
    }

    #[test]
    fn slope_is_twice_the_cosine_of_the_image_ray_and_turns_the_phase() {
        // dL/dd = 2 cos(beta), beta between tx' - rx and n; positive; phase -(4 pi / lambda)
        // cos(beta) dd for a small move, against central differences of -2 pi L / lambda
        let lambda = 0.0462;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(15);
        for _ in 0..2000 {
            let n = random_normal(&mut rng, 60.0);
            let (t, r) = (random_point(&mut rng, 0.3), random_point(&mut rng, 0.3));
            let g = Geometry::with_normal(t, r, n).unwrap();
            let d = g.nearest_plane_m() + 0.05 + 10.0 * rng.random::<f64>();
            let ray = g.image_of_tx(d) - g.rx_m;
            let cos_beta = g.normal().dot(&ray) / ray.norm();
            let slope = g.path_derivative(d);
            assert!(slope > 0.0 && cos_beta > 0.0);
            assert!((slope - 2.0 * cos_beta).abs() < 1e-12, "d = {d}");
            let h = 1e-5;
            let phase = |x: f64| -2.0 * std::f64::consts::PI * g.path_m(x) / lambda;
            let numeric = (phase(d + h) - phase(d - h)) / (2.0 * h);
            let expect = -4.0 * std::f64::consts::PI / lambda * cos_beta;
            assert!((numeric - expect).abs() < 1e-5 * expect.abs(), "d = {d}");
        }
        // the rover facing a wall turned 15 degrees about z: 2 cos(beta) stays within 0.3 %
        // of 2 from 1.29 m on (the perpendicular wall: within 0.3 % too)
        let tilt = 15f64.to_radians();
        let wall =
            Geometry::with_normal([0.186, 0.0, 0.181], [0.0; 3], [tilt.cos(), tilt.sin(), 0.0])
                .unwrap();
        for g in [wall, rover()] {
            for &d in &[1.29, 3.0, 5.65] {
                assert!((g.path_derivative(d) - 2.0).abs() < 0.0065, "d = {d}");
            }
        }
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
    fn invalid_inputs_are_rejected() {
        assert!(Geometry::new([f64::NAN, 0.0, 0.0], [0.0; 3]).is_err());
        assert!(Geometry::new([0.0; 3], [0.0, f64::INFINITY, 0.0]).is_err());
        assert!(Geometry::with_normal([0.0; 3], [0.0; 3], [0.0; 3]).is_err());
        assert!(Geometry::with_normal([0.0; 3], [0.0; 3], [1.0, f64::NAN, 0.0]).is_err());
        let tiny = Geometry::with_normal([0.0; 3], [0.0; 3], [1e-310, 1e-310, 0.0]).unwrap();
        assert!((tiny.normal().norm() - 1.0).abs() < 1e-15);
        // planes with an antenna beyond them are refused by the slice kernel
        let g = rover();
        assert!(bistatic_path_m(&[1.0, f64::NAN], &g).is_ok());
        assert!(bistatic_path_m(&[0.1], &g).is_err());
        assert!(bistatic_path_m(&[f64::INFINITY], &g).is_err());
        assert_eq!(g.nearest_plane_m(), 0.186);
    }
}
