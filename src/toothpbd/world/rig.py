"""The ground-truth rig: a jaw, a tooth that loosens, and its complications.

The physical stand-in for the lab (``docs/rig.md``): the tooth rotates by θ
about its mesio-distal axis through a rotation centre near the root
(θ > 0 lingual). Each side reacts elastic-plastically (Fig 5-2, 5-3); a
damage state grows with excursions into the plastic region, faster under a
vertical force, and lowers the slope and the ultimate strength (loosening,
Fig 5-1, 5-6). Pig jaws have a hard lingual bone that limits early lingual
excursions and recedes when pushed; plastic jaws have no bone and a glue bond.
Complications: gum damage beyond an angle, root fracture, bone fracture.
Extraction happens when the tooth is loose and pulled upward.

The rig knows the truth; the analysis never reads it (only the truth sidecar
that tests and scoring metrics use). A :class:`Tooth` is stepped in time with
the angle imposed by whoever holds the forceps, so one scalar step is a handful
of float operations (the demonstrator runs hundreds of thousands of them).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from toothpbd.world.params import RigConfig, SideConfig


@dataclass(frozen=True)
class SideParams:
    """Reaction parameters of one side of one sampled tooth."""

    stiffness_Nm_per_rad: float
    ultimate_torque_Nm: float
    ultimate_ratio: float
    yield_fraction: float
    drop_slope_fraction: float
    residual_fraction: float


@dataclass(frozen=True)
class ToothParams:
    """One sampled tooth: both sides, bone, glue, complication thresholds, geometry."""

    jaw: str
    tooth: str
    lingual: SideParams
    buccal: SideParams
    damage_rate: float
    gap_per_damage_rad: float
    bone_stiffness_Nm_per_rad: float
    bone_angle_rad: float
    bone_fracture_torque_Nm: float
    glue_torque_Nm: float
    gum_angle_lingual_rad: float
    gum_angle_buccal_rad: float
    root_fracture_torque_Nm: float
    root_depth_m: float
    force_height_m: float

    def to_dict(self) -> dict:
        return asdict(self)


def _side(base: SideConfig, scale: float, stiffness_scale: float) -> SideParams:
    return SideParams(
        stiffness_Nm_per_rad=base.stiffness_Nm_per_rad * stiffness_scale,
        ultimate_torque_Nm=base.ultimate_torque_Nm * scale,
        ultimate_ratio=base.ultimate_ratio,
        yield_fraction=base.yield_fraction,
        drop_slope_fraction=base.drop_slope_fraction,
        residual_fraction=base.residual_fraction,
    )


#: standard normal deviates that make one tooth of the rig population (:func:`tooth_from_deviates`)
N_DEVIATES = 13


def sample_tooth(jaw: str, tooth: str, cfg: RigConfig, rng: np.random.Generator) -> ToothParams:
    """Draw one tooth of type ``tooth`` on a ``jaw`` jaw from the rig population.

    Strength scales with the tooth type (``tooth_strength``) and, like the
    stiffness, varies log-normally from tooth to tooth (``tooth_variation``;
    ``plastic_variation`` for the manufactured plastic jaws). The depth of the
    rotation centre and the height of the rocking force vary log-normally by
    ``root_depth_variation`` and ``force_height_variation``. The tooth is
    :func:`tooth_from_deviates` of the next :data:`N_DEVIATES` standard normals of ``rng``.
    """
    if tooth not in cfg.tooth_strength:
        raise KeyError(tooth)
    return tooth_from_deviates(jaw, tooth, cfg, rng.standard_normal(N_DEVIATES))


def pair_deviates(z: np.ndarray, difference: float, rng: np.random.Generator) -> np.ndarray:
    """The deviates of the second tooth of a pair whose first tooth has deviates ``z``.

    ``z₂ = √(1 − d²) z + d e``, ``e`` fresh standard normals of ``rng`` and ``d`` the
    ``difference`` in [0, 1]: each of ``z₂`` is standard normal like ``z``'s and
    correlated with it by √(1 − d²), so the two teeth of a pair come from the same
    population (either can be first), differ by ``d`` standard deviations of
    independent variation (d = 0: the same tooth; d = 1: two independent teeth), like
    the opposite teeth of one jaw (Sec 8-2-3). Shape (:data:`N_DEVIATES`,).
    """
    z = np.asarray(z, dtype=float)
    if difference == 0:
        return z.copy()
    e = rng.standard_normal(z.shape)
    return math.sqrt(1.0 - difference * difference) * z + difference * e


def tooth_from_deviates(jaw: str, tooth: str, cfg: RigConfig, z: np.ndarray) -> ToothParams:
    """The tooth of the rig population (:func:`sample_tooth`) that the standard normal
    deviates ``z`` (shape (:data:`N_DEVIATES`,)) make: each log-normal factor is
    exp(sd · zᵢ), each gum angle its mean + ``gum_angle_sd_rad`` · zᵢ."""
    if tooth not in cfg.tooth_strength:
        raise KeyError(tooth)
    z = np.asarray(z, dtype=float)
    v = cfg.tooth_variation if jaw == "pig" else cfg.plastic_variation
    type_scale = cfg.tooth_strength[tooth]
    draw = np.exp(v * z[:6])
    if jaw == "pig":
        lingual = _side(cfg.pig_lingual, type_scale * draw[0], draw[1])
        buccal = _side(cfg.pig_buccal, type_scale * draw[2], draw[3])
        bone_k, glue, rate, gap = (cfg.bone_stiffness_Nm_per_rad * draw[4], 0.0,
                                   cfg.damage_rate, cfg.gap_per_damage_rad)
    else:
        lingual = _side(cfg.plastic, draw[0], draw[1])
        buccal = _side(cfg.plastic, draw[2], draw[3])
        bone_k, glue, rate, gap = (cfg.plastic_bone_stiffness_Nm_per_rad * draw[4],
                                   cfg.glue_torque_Nm * draw[4], cfg.plastic_damage_rate,
                                   cfg.plastic_gap_per_damage_rad)
    sd = cfg.gum_angle_sd_rad
    return ToothParams(
        jaw=jaw,
        tooth=tooth,
        lingual=lingual,
        buccal=buccal,
        damage_rate=rate * float(draw[5]),
        gap_per_damage_rad=gap,
        bone_stiffness_Nm_per_rad=float(bone_k),
        bone_angle_rad=cfg.bone_angle_rad * float(np.exp(v * z[6])),
        bone_fracture_torque_Nm=cfg.bone_fracture_torque_Nm * float(np.exp(v * z[7])),
        glue_torque_Nm=float(glue),
        gum_angle_lingual_rad=cfg.gum_angle_lingual_rad + float(sd * z[8]),
        gum_angle_buccal_rad=cfg.gum_angle_buccal_rad + float(sd * z[9]),
        root_fracture_torque_Nm=cfg.root_fracture_torque_Nm * float(np.exp(v * z[10])),
        root_depth_m=cfg.root_depth_m * float(np.exp(cfg.root_depth_variation * z[11])),
        force_height_m=cfg.force_height_m * float(np.exp(cfg.force_height_variation * z[12])),
    )


def fibre_torque(x: float, k: float, tu: float, ratio: float, drop: float,
                 residual: float) -> float:
    """Elastic-plastic fibre torque on an excursion ``x`` ≥ 0 (Fig 5-2).

    ``tu tanh(k x / tu)`` (slope ``k`` at 0, plateau at ``tu``) up to the
    ultimate-strength angle ``ratio tu / k``, then a linear drop of slope
    ``drop k`` down to ``residual tu``.
    """
    if x <= 0.0:
        return 0.0
    xu = ratio * tu / k
    if x <= xu:
        return tu * math.tanh(k * x / tu)
    peak = tu * math.tanh(ratio)
    return max(residual * tu, peak - drop * k * (x - xu))


@dataclass
class Event:
    """Something the rig did, on the rig's clock."""

    t_s: float
    kind: str
    side: str | None = None
    value: float | None = None


@dataclass
class Tooth:
    """The state of one tooth on the rig, stepped with the imposed angle.

    Attributes
    ----------
    damage : float
        Loss of fibre attachment in [0, 1): the slope of both sides is
        ``(1 − damage)`` times the intact slope, the ultimate torque
        ``(1 − damage)^p`` times (p = ``ultimate_torque_damage_exponent``).
    bone_angle_rad : float
        Where the hard lingual bone starts (pig jaws); it recedes when pushed.
    """

    params: ToothParams
    cfg: RigConfig
    damage: float = 0.0
    bone_angle_rad: float = 0.0
    bone_intact: bool = True
    bone_strength: float = 1.0
    glue_intact: bool = True
    loose: bool = False
    extracted: bool = False
    root_fractured: bool = False
    gum_damaged: bool = False
    pull_time_s: float = 0.0
    crack_offset_Nm: float = 0.0
    max_excursion: dict[str, float] = field(default_factory=lambda: {"lingual": 0.0,
                                                                       "buccal": 0.0})
    events: list[Event] = field(default_factory=list)
    _beyond_ultimate: bool = False
    _excursion_peak: float = 0.0
    _last_x: float = 0.0
    _last_theta_sign: float = 0.0

    def __post_init__(self) -> None:
        self.bone_angle_rad = self.params.bone_angle_rad
        self.glue_intact = self.params.glue_torque_Nm > 0.0

    # -------------------------------------------------------------- properties

    def side_params(self, side: str) -> SideParams:
        return self.params.lingual if side == "lingual" else self.params.buccal

    def slope(self, side: str) -> float:
        """Current elastic slope of ``side``, Nm/rad."""
        return self.side_params(side).stiffness_Nm_per_rad * (1.0 - self.damage)

    def ultimate_torque(self, side: str) -> float:
        p = self.cfg.ultimate_torque_damage_exponent
        return self.side_params(side).ultimate_torque_Nm * (1.0 - self.damage) ** p

    def ultimate_angle(self, side: str) -> float:
        """Excursion of the ultimate strength on ``side`` (beyond the gap), rad."""
        sp = self.side_params(side)
        return sp.ultimate_ratio * self.ultimate_torque(side) / self.slope(side)

    def yield_angle(self, side: str) -> float:
        sp = self.side_params(side)
        return math.atanh(sp.yield_fraction) * self.ultimate_torque(side) / self.slope(side)

    @property
    def gap_rad(self) -> float:
        """Dead zone around the rest position that grows as the socket widens (Fig 5-4)."""
        return self.params.gap_per_damage_rad * self.damage

    # -------------------------------------------------------------------- step

    def reaction(self, theta: float) -> tuple[float, float]:
        """Torque (Nm, sign of θ) that holds the tooth at ``theta``; and its bone part."""
        if self.extracted:
            return 0.0, 0.0
        side = "lingual" if theta >= 0.0 else "buccal"
        sp = self.side_params(side)
        return self._reaction(theta, side, sp, self.slope(side), self.ultimate_torque(side))

    def _reaction(self, theta: float, side: str, sp: SideParams, k: float, tu: float
                  ) -> tuple[float, float]:
        """Fibre reaction (Fig 5-2) less the open cracks, plus bone and glue; and the bone part.

        ``k`` and ``tu`` are the current slope and ultimate torque of ``side``.
        The glue bond adds ``glue_torque_Nm tanh(x / (glue_ramp_fraction
        glue_break_angle_rad))`` until it breaks.
        """
        x = abs(theta)
        x_eff = max(0.0, x - self.gap_rad)
        if self.root_fractured:
            torque = sp.residual_fraction * tu * math.tanh(k * x_eff / tu)
        else:
            torque = fibre_torque(x_eff, k, tu, sp.ultimate_ratio, sp.drop_slope_fraction,
                                  sp.residual_fraction)
        torque = max(0.0, torque - self.crack_offset_Nm)
        bone = 0.0
        if side == "lingual" and self.bone_intact and self.params.bone_stiffness_Nm_per_rad > 0:
            bone = self.params.bone_stiffness_Nm_per_rad * self.bone_strength * max(
                0.0, x - self.bone_angle_rad)
        if self.glue_intact:
            g = self.params.glue_torque_Nm
            torque += g * math.tanh(x / (self.cfg.glue_ramp_fraction
                                         * self.cfg.glue_break_angle_rad))
        total = torque + bone
        return (total if theta >= 0.0 else -total), bone

    def step(self, t: float, theta: float, fz_N: float, dt: float,
             rng: np.random.Generator) -> float:
        """Advance the tooth state by ``dt`` with the angle ``theta`` and vertical force ``fz_N``.

        The steps, in order: the reaction at ``theta`` with the state of the
        previous step (:meth:`_reaction`); fibre tearing and cracks
        (:meth:`_tear_fibres`), crack healing (:meth:`_heal_cracks`); the
        ultimate-strength crossing (:meth:`_track_ultimate_strength`); the hard
        lingual bone (:meth:`_push_bone`); the glue bond (:meth:`_break_glue`);
        gum damage and root fracture (:meth:`_complications`); loosening
        (:meth:`_loosen`); extraction (:meth:`_extract`).

        Parameters
        ----------
        t : float
            Rig clock, s (the time stamp of the events).
        theta : float
            Imposed angle, rad (+ lingual).
        fz_N : float
            Vertical force applied to the tooth, N (+ pulls up).
        dt : float
            Step, s.
        rng : numpy.random.Generator
            Draws the cracks.

        Returns
        -------
        float
            The torque about the rotation centre that holds the tooth at
            ``theta`` (what the forceps apply), Nm.
        """
        if self.extracted:
            return 0.0
        side = "lingual" if theta >= 0.0 else "buccal"
        sp = self.side_params(side)
        torque, bone = self._reaction(theta, side, sp, self.slope(side),
                                      self.ultimate_torque(side))
        x = abs(theta)
        x_eff = max(0.0, x - self.gap_rad)
        dx = self._excursion_change(theta, x)
        xy = self.yield_angle(side)
        plastic = x_eff > xy
        if dx > 0.0 and plastic and not self.root_fractured:
            self._tear_fibres(t, side, x_eff, xy, dx, fz_N, dt, rng)
        self._heal_cracks(dt)
        self._track_ultimate_strength(t, side, abs(torque), x, dx, plastic)
        if bone > 0.0:
            self._push_bone(t, side, x, bone, dt)
        self._break_glue(t, side, x)
        if self.cfg.complications:
            self._complications(t, side, x, x_eff, abs(torque))
        self.max_excursion[side] = max(self.max_excursion[side], x)
        self._loosen(t)
        self._extract(t, fz_N, dt)
        return torque

    def _excursion_change(self, theta: float, x: float) -> float:
        """Change of the excursion ``x = |theta|`` since the last step, rad (> 0: outward).

        On crossing the rest position the whole new excursion counts as outward.
        """
        dx = x - self._last_x if (theta >= 0.0) == (self._last_theta_sign >= 0.0) else x
        self._last_x = x
        self._last_theta_sign = theta
        return dx

    def _tear_fibres(self, t: float, side: str, x_eff: float, xy: float, dx: float,
                     fz_N: float, dt: float, rng: np.random.Generator) -> None:
        """Damage of an outward step ``dx`` beyond the yield angle ``xy``, and cracks.

        The damage grows with the plastic excursion, scaled by the vertical force
        (Sec 5-1-1: F_z helps tear the fibres), up to ``max_damage``. Cracks
        happen at ``crack_rate_per_s`` (Fig 4-7): a torque step of
        ``crack_torque_drop_Nm`` and ``crack_damage`` more damage.
        """
        cfg = self.cfg
        fz_mult = 1.0 - cfg.fz_damage_effect * (1.0 - min(1.0, abs(fz_N) / cfg.fz_reference_N))
        dd = self.params.damage_rate * fz_mult * ((x_eff - xy) / xy) * (dx / xy)
        self.damage = min(cfg.max_damage, self.damage + dd * (1.0 - self.damage))
        if cfg.crack_rate_per_s > 0.0 and rng.random() < cfg.crack_rate_per_s * dt:
            self.crack_offset_Nm += cfg.crack_torque_drop_Nm
            self.damage = min(cfg.max_damage, self.damage + cfg.crack_damage)
            self.events.append(Event(t, "crack", side, cfg.crack_torque_drop_Nm))

    def _heal_cracks(self, dt: float) -> None:
        """Cracks are transient steps: the open offset closes by ``crack_heal_rate_per_s``
        crack steps (``crack_torque_drop_Nm``) per second, one step in ~2 s."""
        if self.crack_offset_Nm > 0.0:
            cfg = self.cfg
            self.crack_offset_Nm = max(0.0, self.crack_offset_Nm - cfg.crack_heal_rate_per_s
                                       * cfg.crack_torque_drop_Nm * dt)

    def _track_ultimate_strength(self, t: float, side: str, torque: float, x: float,
                                 dx: float, plastic: bool) -> None:
        """The ultimate-strength event (truth for the detector of Fig 6-11).

        The holding torque ``torque`` (Nm, ≥ 0) starts to fall while the tooth
        is pushed further into the plastic region — past the peak of the static
        curve, or because the fibres tear faster than the push loads them: a
        fall below ``1 − ultimate_drop_fraction`` of the excursion's peak. Once
        per outward excursion; moving back resets it.
        """
        if dx > 0.0 and plastic:
            if torque > self._excursion_peak:
                self._excursion_peak = torque
            elif (torque < (1.0 - self.cfg.ultimate_drop_fraction) * self._excursion_peak
                  and not self._beyond_ultimate):
                self._beyond_ultimate = True
                self.events.append(Event(t, "ultimate_strength", side, x))
        elif dx < 0.0:
            self._excursion_peak = 0.0
            self._beyond_ultimate = False

    def _push_bone(self, t: float, side: str, x: float, bone: float, dt: float) -> None:
        """The hard lingual bone under a push of ``bone`` Nm (pig jaws).

        It is pushed aside (``bone_recede_rate``) and softened
        (``bone_soften_rate``) by every push into it, so the abrupt F_y climb of
        Fig 5-1 fades; it breaks above ``bone_fracture_torque_Nm`` (a
        complication).
        """
        cfg = self.cfg
        pen = x - self.bone_angle_rad
        self.bone_angle_rad += cfg.bone_recede_rate * pen * dt
        self.bone_strength = max(0.0, self.bone_strength - cfg.bone_soften_rate * pen * dt)
        if bone > self.params.bone_fracture_torque_Nm and cfg.complications:
            self.bone_intact = False
            self.events.append(Event(t, "bone_fracture", side, bone))

    def _break_glue(self, t: float, side: str, x: float) -> None:
        """The glue bond of a plastic jaw breaks beyond ``glue_break_angle_rad``."""
        if self.glue_intact and x > self.cfg.glue_break_angle_rad:
            self.glue_intact = False
            self.events.append(Event(t, "glue_break", side, x))

    def _complications(self, t: float, side: str, x: float, x_eff: float,
                       torque: float) -> None:
        """Gum damage beyond the side's gum angle; root fracture above the root's strength
        ``torque`` (Nm, ≥ 0) or ``root_fracture_margin_rad`` beyond the ultimate angle."""
        gum = (self.params.gum_angle_lingual_rad if side == "lingual"
               else self.params.gum_angle_buccal_rad)
        if x > gum and not self.gum_damaged:
            self.gum_damaged = True
            self.events.append(Event(t, "gum_damage", side, x))
        if not self.root_fractured and (
                torque > self.params.root_fracture_torque_Nm
                or x_eff > self.ultimate_angle(side) + self.cfg.root_fracture_margin_rad):
            self.root_fractured = True
            self.events.append(Event(t, "root_fracture", side, torque))

    def _loosen(self, t: float) -> None:
        """Loose once the lingual slope is below ``loose_slope_fraction`` of its intact value."""
        if not self.loose and self.slope("lingual") < self.cfg.loose_slope_fraction * \
                self.params.lingual.stiffness_Nm_per_rad:
            self.loose = True
            self.events.append(Event(t, "loose", None, self.damage))

    def _extract(self, t: float, fz_N: float, dt: float) -> None:
        """Out once loose (or root-fractured) and pulled up above ``extraction_pull_N``
        for ``extraction_hold_s``."""
        cfg = self.cfg
        if (self.loose or self.root_fractured) and fz_N > cfg.extraction_pull_N:
            self.pull_time_s += dt
            if self.pull_time_s >= cfg.extraction_hold_s:
                self.extracted = True
                self.events.append(Event(t, "extracted", None, fz_N))
        else:
            self.pull_time_s = 0.0

    def contact_wrench(self, torque_Nm: float, fz_applied_N: float,
                       fy_applied_N: float) -> tuple[float, float]:
        """Forces on the tooth at the rotation centre, tooth frame: (F_y, F_z), N.

        The rocking torque is applied by a horizontal force at
        ``force_height_m`` above the rotation centre (so ``F_y = −T_x / h``,
        the anti-correlation of Table 4-1); the vertical force causes a small
        natural F_y (``fz_fy_coupling``); the rocking itself presses the tooth
        into the socket, a vertical reaction of ``rocking_fz_N_per_Nm`` per Nm
        of torque (Fig 8-7); ``fy_applied_N`` is any sideways force of the hand.
        """
        if self.extracted:
            return 0.0, 0.0
        cfg = self.cfg
        fy = -torque_Nm / self.params.force_height_m + cfg.fz_fy_coupling * fz_applied_N \
            + fy_applied_N
        fz = fz_applied_N - cfg.rocking_fz_N_per_Nm * abs(torque_Nm)
        return fy, fz
