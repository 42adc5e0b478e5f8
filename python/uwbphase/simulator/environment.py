"""The hall: floor, the target plate and its attached scatterers, clutter, diffuse multipath.

Frames. The *world* frame has the floor at ``z = 0``; the robot drives along world ``x`` without
turning, carrying the radar frame (x forward, y left, z up) whose origin is at world
``(x_robot, 0, mount_height_m)``. So a world point ``s`` sits at ``s - (x_robot, 0, H)`` in the
radar frame and the floor is the plane ``z = -H`` there. The plate's reflecting face is vertical,
turned by ``tilt_deg`` about the vertical axis: unit normal ``n = (cos t, sin t, 0)`` (the same
in both frames, the robot does not turn), through the world point ``(plate_x_m, 0, 0)``. In the
radar frame it is the plane ``n . p = d`` with the true distance along the normal
``d = cos(t) (plate_x_m - x_robot)`` (tilt 0: the plane ``x = d``, ``d = plate_x_m - x_robot``).

Paths (radar frame; ``tx``, ``rx`` the antennas; mirror in the plate ``M_p(p) = p - 2 (n . p -
d) n`` (tilt 0: ``(2d - x, y, z)``), mirror in the floor ``M_f(x, y, z) = (x, y, -2H - z)``).
The face is treated as an infinite mirror; the specular point lies ``d tan(t)`` beside the
plate's centre line, so a tilted plate must be wide enough to hold it. Not modelled: the
plate's shadow (point scatterers behind the face stay visible; behind the 4 m wall panel 13-23
of the benchmark hall's 200 diffuse scatterers are shadowed from the radar between 1.5 and
5.6 m, those within 1.5 m of the echo's path at -15 to -30 dB of it, for either tilt). An
image path of length ``L = |tx_image - rx|`` has spreading ``1/L``; a point scatterer ``s`` has
``L = |s - tx| + |s - rx|`` and spreading ``rho / (|s - tx| |s - rx|)`` (``rho = sqrt(RCS /
4 pi)``, metres). The amplitude returned here excludes the antenna gains (applied by the radar
model from the departure / arrival direction cosines returned alongside).

* LOS ``tx -> rx``: ``L = |tx - rx|``, amplitude ``1/L``.
* LOS floor bounce: image ``M_f(tx)``, amplitude ``Gamma_f / L``.
* plate (specular): image ``M_p(tx)``, ``L(d) = |M_p(tx) - rx|`` (uwbphase.geometry; tilt 0:
  ``sqrt((2d - tx_x - rx_x)^2 + (tx_y - rx_y)^2 + (tx_z - rx_z)^2)``), amplitude
  ``Gamma_p / L``.
* plate + floor: ``tx -> floor -> plate -> rx`` and ``tx -> plate -> floor -> rx`` share the
  image ``M_p(M_f(tx))`` (the two mirrors commute: the face is vertical); the unfolded
  straight ray from ``rx`` to that image crosses the two planes in one order, which is the one
  real path (for the rover, tx above rx, it is ``tx -> plate -> floor -> rx``). Amplitude
  ``Gamma_p Gamma_f / L``,
  ``L - L_plate ~ ((2H + tx_z + rx_z)^2 - (tx_z - rx_z)^2) / (4 d)``: a few cm, inside one bin,
  with the distance- and wavelength-dependent phase ``-2 pi dL / lambda`` (Fresnel-zone fading:
  with ``Gamma_f < 0`` deep fades where ``dL = k lambda``, at different ``d`` on ch 5 and 9).
  The floor-plate-floor path would have its plate hit below the floor and does not exist.
* target-attached point scatterers (plate edges, the plate's foot on the floor, stand feet),
  moving with the plate and turned with it (offsets along its normal and along its face);
* static clutter (racks, pillar, machines, the wall behind the robot) and diffuse multipath,
  world-fixed point scatterers whose bistatic ranges change only through the robot's motion.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "PATH_LOS",
    "PATH_LOS_FLOOR",
    "PATH_PLATE",
    "PATH_PLATE_FLOOR",
    "PATH_TARGET_SCATTERER",
    "PATH_CLUTTER",
    "PATH_DIFFUSE",
    "Plate",
    "Environment",
    "PathSet",
    "hall",
    "propagation_paths",
]

PATH_LOS = 0
PATH_LOS_FLOOR = 1
PATH_PLATE = 2
PATH_PLATE_FLOOR = 3
PATH_TARGET_SCATTERER = 4
PATH_CLUTTER = 5
PATH_DIFFUSE = 6


@dataclass(frozen=True)
class Plate:
    """A flat steel plate facing the robot: its face is the vertical world plane through
    ``(x_m, 0, 0)`` with normal ``(cos t, sin t, 0)``, ``t = tilt_deg`` (0: the plane
    ``x = x_m``).

    ``attached_m``: point scatterers fixed to the plate, offsets ``(dx, y, z_world)`` from the
    face's centre line (dx along the normal, < 0: in front of it; y along the face, to the left
    seen from the robot), with amplitudes ``attached_rho_m`` and scattering phases
    ``attached_phase_rad``. ``attached_on_edge_line`` marks the points that stand for a
    horizontal edge (the top edge, the foot on the floor): a line scatterer returns mostly from
    its stationary-phase point, which moves along the face with the specular point, so their
    ``y`` is added to the specular point's position along the face (clamped to the plate's
    width; 0 for an untilted plate and antennas in the x-z plane).
    """

    x_m: float = 7.0
    width_m: float = 1.0
    bottom_z_m: float = 0.02
    top_z_m: float = 1.2
    #: Specular reflection coefficient of the face (steel: ~ -1; magnitude < 1 for the finite
    #: plate's imperfect specular return). Sign: a perfect conductor flips the E-field.
    reflectivity: float = -0.9
    attached_m: tuple[tuple[float, float, float], ...] = (
        (0.0, 0.5, 0.34),  # left edge, near the specular height
        (0.0, -0.5, 0.34),  # right edge
        (0.0, 0.0, 1.2),  # top edge
        (-0.02, 0.0, 0.02),  # bottom edge / floor under the plate
        (-0.30, 0.35, 0.03),  # stand foot, left
        (-0.30, -0.35, 0.03),  # stand foot, right
    )
    attached_rho_m: tuple[float, ...] = (0.10, 0.10, 0.08, 0.12, 0.06, 0.06)
    attached_phase_rad: tuple[float, ...] = (0.4, -2.1, 1.3, 2.8, -0.7, 0.9)
    attached_on_edge_line: tuple[bool, ...] = (False, False, True, True, False, False)
    #: rotation of the face about the vertical axis, degrees (positive: the normal turns
    #: towards +y); |tilt| < 90
    tilt_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.tilt_deg) and abs(self.tilt_deg) < 90.0):
            raise ValueError(f"Plate.tilt_deg must be finite and in (-90, 90), got {self.tilt_deg}")
        k = len(self.attached_m)
        lengths = (len(self.attached_rho_m), len(self.attached_phase_rad))
        if lengths != (k, k) or len(self.attached_on_edge_line) != k:
            raise ValueError(
                f"Plate: attached_m has {k} scatterers; attached_rho_m, attached_phase_rad and "
                f"attached_on_edge_line must have as many, got {lengths} and "
                f"{len(self.attached_on_edge_line)}"
            )

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the face, ``(cos t, sin t, 0)`` (world and radar frame)."""
        t = np.deg2rad(self.tilt_deg)
        return np.array([np.cos(t), np.sin(t), 0.0])

    def robot_x_m(self, distance_m: np.ndarray) -> np.ndarray:
        """World x of the radar origin with the face at ``distance_m`` along the normal:
        ``d = cos(t) (x_m - x_robot)``, so ``x_robot = x_m - d / cos(t)``."""
        return self.x_m - np.asarray(distance_m, dtype=np.float64) / self.normal[0]


@dataclass(frozen=True, eq=False)
class Environment:
    """Everything in the world that reflects: floor, plate, clutter and diffuse scatterers."""

    plate: Plate = field(default_factory=Plate)
    #: Floor reflection coefficient at the (grazing) angles of interest: a highly reflective
    #: epoxy/concrete floor, vertical polarisation below the Brewster angle, |Gamma| ~ 0.5-0.8,
    #: negative (the grazing two-ray cancellation sign).
    floor_reflection: float = -0.7
    #: Static discrete scatterers, world positions (n, 3), rho (n,), scattering phase (n,).
    clutter_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    clutter_rho_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    clutter_phase_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: Diffuse scatterers (many, weak), same layout.
    diffuse_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    diffuse_rho_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    diffuse_phase_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    name: str = "hall"


# Discrete static clutter of the industrial-IoT-lab-like hall (world frame, floor z = 0, plate
# face at x = 7 m): metal shelving uprights along the left wall, a pillar, machines, a cart and
# the wall behind the robot's start (seen through the antennas' back lobe).
_HALL_CLUTTER = (
    # x_m, y_m, z_m, rho_m, phase_rad
    (2.0, 2.3, 1.0, 0.40, 0.3),  # shelving upright A
    (4.2, 2.3, 0.6, 0.50, -1.9),  # shelving upright B
    (6.3, 2.4, 1.2, 0.40, 2.2),  # shelving upright C
    (5.0, -2.6, 1.0, 0.70, 1.1),  # concrete pillar with steel corner guard
    (8.6, -1.5, 0.8, 0.60, -0.4),  # machine corner beyond the plate, off-axis
    (9.8, 1.8, 1.0, 0.70, 2.9),  # steel cabinet
    (-2.5, 0.4, 1.0, 1.20, -2.6),  # wall behind the robot (back lobe)
    (3.0, -1.4, 0.4, 0.25, 0.8),  # trolley
    (7.8, 1.1, 0.3, 0.30, -1.2),  # table leg behind-left of the plate
)


def hall(
    seed: int = 2025,
    *,
    plate: Plate | None = None,
    n_diffuse: int = 200,
    diffuse_amplitude: float = 0.065,
    diffuse_decay_m: float = 30.0,
    reference_robot_x_m: float = 3.5,
    mount_height_m: float = 0.25,
    max_range_m: float = 7.0,
    diffuse_cap: float = 1.4,
) -> Environment:
    """The benchmark hall: fixed clutter plus ``n_diffuse`` diffuse scatterers drawn from ``seed``.

    Diffuse scatterers fill the CIR window's delays: around the reference robot position
    ``x_ref`` each sits at range ``r`` in [0.6, max_range] m (uniform over the floor area),
    azimuth ``U(-pi, pi)``, height ``U(0, 3)`` m, never on the robot's lane (|y| >= 0.8 m).
    Their strengths follow an exponential power-delay profile at ``x_ref``: at excess bistatic
    path ``e`` (over the LOS) ``rho / (R1 R2) = A0 exp(-e / (2 decay)) r``, ``r`` Rayleigh with
    ``E r^2 = 1``, so each one's power decays as ``exp(-e / decay)`` (metal shelving: a long,
    strong tail; with the area-uniform density the summed profile decays slower still). Away from
    ``x_ref`` the geometry (1 / (R1 R2)) changes the strengths as the robot moves, as in a real
    hall; ``rho <= cap A0 r_perp^2`` keeps a scatterer the robot drives past (lane distance
    ``r_perp``) below ``cap A0``. Deterministic in ``seed``.

    Calibration: ``diffuse_cap = 1.4`` was chosen (among 1.0, 1.4, 2.0) as the level at which the
    CFAR baseline's pooled error over the 8 benchmark trajectories is of the order the paper
    reports for its hall (the demo's CFAR row: AE90 28 cm, MAE 20 cm vs the paper's 27 and
    16 cm); in the calibration runs (the demo with the cap changed) 1.0 made CFAR right 95 % of
    the time (AE90 7 cm), 2.0 only 85 % (AE90 78 cm). Only the
    simulator was calibrated, against the paper's baseline row; no pipeline parameter was.
    """
    plate = plate or Plate()
    rng = np.random.default_rng(seed)
    cl = np.array(_HALL_CLUTTER, dtype=np.float64)
    rx_world = np.array([reference_robot_x_m, 0.0, mount_height_m])
    r = np.sqrt(rng.uniform(0.6**2, max_range_m**2, n_diffuse))  # uniform over the floor area
    az = rng.uniform(-np.pi, np.pi, n_diffuse)
    z = rng.uniform(0.0, 3.0, n_diffuse)
    horizontal = np.sqrt(np.maximum(r**2 - (z - mount_height_m) ** 2, 0.36))
    x = reference_robot_x_m + horizontal * np.cos(az)
    y = horizontal * np.sin(az)
    y = np.where(np.abs(y) < 0.8, np.copysign(0.8, y) + 0.3 * y, y)  # keep the lane clear
    pos = np.stack([x, y, z], axis=1)
    # rho = A0 exp(-e / (2 decay)) r R1 R2 at the reference position (R1 ~ R2 ~ |s - rx|)
    r1 = np.linalg.norm(pos - rx_world, axis=1)
    excess_m = np.maximum(2.0 * r1 - 0.26, 0.0)
    rayleigh = np.sqrt(rng.exponential(1.0, n_diffuse))
    rho = diffuse_amplitude * np.exp(-excess_m / (2.0 * diffuse_decay_m)) * rayleigh * r1**2
    # cap: passing at its lane distance r_perp the scatterer stays below A_max = cap * A0
    r_perp = np.hypot(y, z - mount_height_m)
    rho = np.minimum(rho, diffuse_cap * diffuse_amplitude * r_perp**2)
    phase = rng.uniform(-np.pi, np.pi, n_diffuse)
    return Environment(
        plate=plate,
        clutter_m=cl[:, :3].copy(),
        clutter_rho_m=cl[:, 3].copy(),
        clutter_phase_rad=cl[:, 4].copy(),
        diffuse_m=pos,
        diffuse_rho_m=rho,
        diffuse_phase_rad=phase,
        name=f"hall(seed={seed})",
    )


@dataclass(frozen=True)
class PathSet:
    """Propagation paths for n captures x K paths (radar frame)."""

    length_m: np.ndarray  # float64[n, K]
    amplitude: np.ndarray  # complex128[n, K]: reflection coefficients x spreading, no antennas
    cos_departure: np.ndarray  # float64[n, K]: x-component of the unit departure vector at tx
    cos_arrival: np.ndarray  # float64[n, K]: x-component of the unit vector rx -> incoming
    kind: np.ndarray  # int8[K]: PATH_* label of each path


def _image_path(tx_image: np.ndarray, rx_image: np.ndarray, tx: np.ndarray, rx: np.ndarray):
    """Length and direction cosines of an image path: L = |tx_image - rx| = |rx_image - tx|."""
    v = tx_image - rx  # rx -> (unfolded) source: the arrival direction
    length = np.linalg.norm(v, axis=-1)
    w = rx_image - tx  # tx -> (unfolded) receiver: the departure direction
    return length, w[..., 0] / length, v[..., 0] / length


def _point_paths(points_radar: np.ndarray, tx: np.ndarray, rx: np.ndarray):
    """Point scatterers (n, K, 3) in the radar frame: L = R1 + R2, 1 / (R1 R2), cosines."""
    a = points_radar - tx
    b = points_radar - rx
    r1 = np.sqrt(np.einsum("...i,...i->...", a, a))
    r2 = np.sqrt(np.einsum("...i,...i->...", b, b))
    return r1 + r2, 1.0 / (r1 * r2), a[..., 0] / r1, b[..., 0] / r2


def propagation_paths(
    env: Environment,
    distance_m: np.ndarray,
    *,
    tx_position_m: np.ndarray,
    rx_position_m: np.ndarray,
    mount_height_m: float,
    floor_bounces: bool = True,
    target_scatterers: bool = True,
    static_clutter: bool = True,
    diffuse_count: int = 0,
) -> PathSet:
    """All paths for captures with true plate distances ``distance_m`` (n,).

    The robot's world position is ``x_robot = plate.x_m - d / cos(tilt)`` (the plate is fixed in
    the world).
    """
    d = np.asarray(distance_m, dtype=np.float64).reshape(-1)
    n = d.shape[0]
    tx = np.asarray(tx_position_m, dtype=np.float64)
    rx = np.asarray(rx_position_m, dtype=np.float64)
    h = float(mount_height_m)
    gf = float(env.floor_reflection)
    gp = float(env.plate.reflectivity)

    def floor(p):  # M_f: z -> -2H - z
        q = np.array(p, dtype=np.float64, copy=True)
        q[..., 2] = -2.0 * h - q[..., 2]
        return q

    normal = env.plate.normal

    def plate(p):  # M_p(p) = (p - 2 (n . p) n) + 2d n, broadcast over captures
        # (in this order: for n = +x it is 2d - x exactly, the untilted arithmetic)
        q = np.broadcast_to(np.asarray(p, dtype=np.float64), (n, 3))
        along = q[:, 0] * normal[0] + q[:, 1] * normal[1] + q[:, 2] * normal[2]
        return (q - 2.0 * along[:, None] * normal) + 2.0 * d[:, None] * normal

    lengths, amps, cdep, carr, kinds = [], [], [], [], []

    def add(length, amp, c_dep, c_arr, kind):
        lengths.append(np.broadcast_to(length, (n,) + np.shape(length)[1:]).reshape(n, -1))
        amps.append(np.broadcast_to(amp, (n,) + np.shape(amp)[1:]).reshape(n, -1))
        cdep.append(np.broadcast_to(c_dep, (n,) + np.shape(c_dep)[1:]).reshape(n, -1))
        carr.append(np.broadcast_to(c_arr, (n,) + np.shape(c_arr)[1:]).reshape(n, -1))
        kinds.append(np.full(lengths[-1].shape[1], kind, dtype=np.int8))

    # LOS: L = |tx - rx|, amplitude 1 / L
    length, c_dep, c_arr = _image_path(tx, rx, tx, rx)
    add(
        np.full((n, 1), length),
        np.full((n, 1), 1.0 / length),
        np.full((n, 1), c_dep),
        np.full((n, 1), c_arr),
        PATH_LOS,
    )
    if floor_bounces:
        # LOS floor bounce: image M_f(tx), amplitude Gamma_f / L
        length, c_dep, c_arr = _image_path(floor(tx), floor(rx), tx, rx)
        add(
            np.full((n, 1), length),
            np.full((n, 1), gf / length),
            np.full((n, 1), c_dep),
            np.full((n, 1), c_arr),
            PATH_LOS_FLOOR,
        )
    # plate: image M_p(tx), L(d) = |M_p(tx) - rx|, amplitude Gamma_p / L
    length, c_dep, c_arr = _image_path(plate(tx), plate(rx), tx, rx)
    add(length[:, None], (gp / length)[:, None], c_dep[:, None], c_arr[:, None], PATH_PLATE)
    if floor_bounces:
        # plate + floor: image M_p(M_f(tx)), amplitude Gamma_p Gamma_f / L
        length, c_dep, c_arr = _image_path(plate(floor(tx)), plate(floor(rx)), tx, rx)
        add(
            length[:, None],
            (gp * gf / length)[:, None],
            c_dep[:, None],
            c_arr[:, None],
            PATH_PLATE_FLOOR,
        )
    # (n, 3) world
    origin = np.stack([env.plate.robot_x_m(d), np.zeros(n), np.full(n, h)], axis=1)
    if target_scatterers and len(env.plate.attached_m):
        off = np.asarray(env.plate.attached_m, dtype=np.float64)  # (dx, y, z_world)
        c, s = normal[0], normal[1]
        # edge-line points slide with the specular point: p_s = rx + t (M_p(tx) - rx) on the
        # face (n . p_s = d), at (p_s + origin - (x_m, 0, 0)) . (-sin, cos, 0) along it
        image = plate(tx)
        t_s = (d - rx @ normal) / ((image - rx) @ normal)
        p_s = rx + t_s[:, None] * (image - rx) + origin
        half_width = 0.5 * env.plate.width_m
        along_s = np.clip((env.plate.x_m - p_s[:, 0]) * s + p_s[:, 1] * c, -half_width, half_width)
        slide = np.asarray(env.plate.attached_on_edge_line, dtype=bool)
        y = off[None, :, 1] + np.where(slide[None, :], along_s[:, None], 0.0)
        # (x_m, 0, z) + dx n + y t with t = (-sin, cos, 0) along the face (tilt 0: (x_m + dx, y))
        world = np.empty((n, off.shape[0], 3))
        world[:, :, 0] = env.plate.x_m + (off[None, :, 0] * c - y * s)
        world[:, :, 1] = off[None, :, 0] * s + y * c
        world[:, :, 2] = off[None, :, 2]
        length, spread, c_dep, c_arr = _point_paths(world - origin[:, None, :], tx, rx)
        coef = np.asarray(env.plate.attached_rho_m) * np.exp(
            1j * np.asarray(env.plate.attached_phase_rad)
        )
        add(length, coef[None, :] * spread, c_dep, c_arr, PATH_TARGET_SCATTERER)
    for on, pos, rho, ph, kind in (
        (static_clutter, env.clutter_m, env.clutter_rho_m, env.clutter_phase_rad, PATH_CLUTTER),
        (
            diffuse_count > 0,
            env.diffuse_m[:diffuse_count],
            env.diffuse_rho_m[:diffuse_count],
            env.diffuse_phase_rad[:diffuse_count],
            PATH_DIFFUSE,
        ),
    ):
        if not on or len(pos) == 0:
            continue
        # world -> radar frame: s - (x_robot, 0, H)
        length, spread, c_dep, c_arr = _point_paths(pos[None, :, :] - origin[:, None, :], tx, rx)
        coef = rho * np.exp(1j * ph)
        add(length, coef[None, :] * spread, c_dep, c_arr, kind)

    return PathSet(
        length_m=np.concatenate(lengths, axis=1),
        amplitude=np.concatenate(amps, axis=1).astype(np.complex128),
        cos_departure=np.concatenate(cdep, axis=1),
        cos_arrival=np.concatenate(carr, axis=1),
        kind=np.concatenate(kinds),
    )
