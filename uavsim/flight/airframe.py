"""Airframe parameters: mass, inertia, geometry and the aerodynamic coefficient set.

Loaded from ``models/aircraft/<name>/coefficients.json`` and validated once;
a missing, non-numeric or out-of-range entry raises ``ValueError`` naming the
field, the value and what is allowed.  The coefficients are nondimensional,
per radian, in the source's body axes (FRD), with the source's control
surface sign conventions (Beard & McLain, "Small Unmanned Aircraft", ch. 4):
positive elevator gives a nose-down moment, positive aileron a right-wing-down
moment, positive rudder a nose-left moment.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import mujoco

from uavsim.checks import finite_number
from uavsim.paths import models_dir

GRAVITY_MPS2 = 9.81

#: Every coefficient the model uses (Beard & McLain eqs 4.14-4.15 / 4.6-4.13).
COEFFICIENT_NAMES: tuple[str, ...] = (
    "C_L_0", "C_L_alpha", "C_L_q", "C_L_delta_e",
    "C_D_p", "C_D_q", "C_D_delta_e",
    "C_m_0", "C_m_alpha", "C_m_q", "C_m_delta_e",
    "C_Y_0", "C_Y_beta", "C_Y_p", "C_Y_r", "C_Y_delta_a", "C_Y_delta_r",
    "C_ell_0", "C_ell_beta", "C_ell_p", "C_ell_r", "C_ell_delta_a", "C_ell_delta_r",
    "C_n_0", "C_n_beta", "C_n_p", "C_n_r", "C_n_delta_a", "C_n_delta_r",
)

#: Signs physics requires of a statically and dynamically stable airframe.
_SIGNS: dict[str, str] = {
    "C_L_alpha": ">0", "C_m_alpha": "<0", "C_m_q": "<0", "C_m_delta_e": "<0",
    "C_ell_p": "<0", "C_ell_delta_a": ">0", "C_n_beta": ">0", "C_n_r": "<0",
    "C_n_delta_r": "<0", "C_Y_beta": "<0", "C_D_p": ">=0",
}


_LIFT_MAX: dict[tuple, tuple[float, float]] = {}  # lift-curve maxima by (M, alpha0, CL0, CLa): ~5 ms each

_EXP_MAX = 700.0   # exp() argument cap in the stall blend (no overflow far from stall)


def stall_blend(alpha: float, M: float, alpha0: float) -> float:
    """sigma(alpha) of B&M eq. 4.10: 0 well below stall, 1 well above."""
    e1 = math.exp(min(-M * (alpha - alpha0), _EXP_MAX))
    e2 = math.exp(min(M * (alpha + alpha0), _EXP_MAX))
    return (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))


def lift_coefficient_static(airframe: "Airframe", alpha: float) -> float:
    """Static blended lift coefficient CL(alpha) (no rate or surface terms)."""
    k = airframe.coefficients
    s = stall_blend(alpha, airframe.stall_M, airframe.alpha0_rad)
    sa = math.sin(alpha)
    flat = 2.0 * math.copysign(1.0, alpha) * sa * sa * math.cos(alpha)
    return (1.0 - s) * (k["C_L_0"] + k["C_L_alpha"] * alpha) + s * flat


@dataclass(frozen=True)
class Airframe:
    """Inert airframe description (SI units; FRD body axes for inertia/coefficients).

    Attributes:
        name: airframe folder name under ``models/aircraft``.
        mass_kg: total mass [kg].
        Jx_kgm2, Jy_kgm2, Jz_kgm2, Jxz_kgm2: inertia about the CG in FRD axes,
            Jxz = integral of x z dm (Beard's sign convention).
        S_m2, b_m, c_m: wing area, span and mean aerodynamic chord.
        aero_ref_flu_m: point the coefficients are referred to, relative to the CG,
            body FLU axes [m] (the model evaluates the air velocity there and
            transfers the moment to the CG).
        rho_kgpm3: air density [kg/m^3].
        oswald_e: Oswald efficiency in the drag polar.
        stall_M, alpha0_rad: stall blend sharpness and angle (Beard eq. 4.10).
        coefficients: name -> value, every name in COEFFICIENT_NAMES.
        S_prop_m2, C_prop, k_motor_mps: propeller model (uavsim.flight.propulsion).
        elevator_max_rad, aileron_max_rad, rudder_max_rad: surface travel (+-).
        source_path: the coefficient file it came from.
    """

    name: str
    mass_kg: float
    Jx_kgm2: float
    Jy_kgm2: float
    Jz_kgm2: float
    Jxz_kgm2: float
    S_m2: float
    b_m: float
    c_m: float
    aero_ref_flu_m: tuple[float, float, float]
    rho_kgpm3: float
    oswald_e: float
    stall_M: float
    alpha0_rad: float
    coefficients: Mapping[str, float]
    S_prop_m2: float
    C_prop: float
    k_motor_mps: float
    elevator_max_rad: float
    aileron_max_rad: float
    rudder_max_rad: float
    source_path: str = ""
    _cache: dict = field(default_factory=dict, init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        cls = "Airframe"
        positive = ("mass_kg", "Jx_kgm2", "Jy_kgm2", "Jz_kgm2", "S_m2", "b_m", "c_m",
                    "rho_kgpm3", "oswald_e", "stall_M", "alpha0_rad", "S_prop_m2", "C_prop",
                    "k_motor_mps", "elevator_max_rad", "aileron_max_rad", "rudder_max_rad")
        for fname in positive:
            finite_number(cls, fname, getattr(self, fname), minimum=0.0, strict=True)
        finite_number(cls, "Jxz_kgm2", self.Jxz_kgm2)
        if self.oswald_e > 1.0:
            raise ValueError(f"{cls}.oswald_e = {self.oswald_e!r}: must be in (0, 1]")
        if self.alpha0_rad >= math.pi / 2:
            raise ValueError(f"{cls}.alpha0_rad = {self.alpha0_rad!r}: must be in (0, pi/2) rad")
        for fname in ("elevator_max_rad", "aileron_max_rad", "rudder_max_rad"):
            if getattr(self, fname) > math.radians(60):
                raise ValueError(f"{cls}.{fname} = {getattr(self, fname)!r}: must be in (0, 1.047] rad (60 deg)")
        if len(self.aero_ref_flu_m) != 3 or not all(math.isfinite(x) for x in self.aero_ref_flu_m):
            raise ValueError(f"{cls}.aero_ref_flu_m = {self.aero_ref_flu_m!r}: must be 3 finite numbers [m]")
        if math.hypot(*self.aero_ref_flu_m) > self.b_m / 2:
            raise ValueError(f"{cls}.aero_ref_flu_m = {self.aero_ref_flu_m!r}: must lie within b_m/2 of the CG")
        # physical plausibility of the inertia: principal moments obey the triangle inequality
        for lam_name, lam in zip(("I1", "I2", "I3"), self.principal_inertia_kgm2()):
            if lam <= 0:
                raise ValueError(f"{cls}.inertia principal moment {lam_name} = {lam!r}: must be > 0")
        i1, i2, i3 = self.principal_inertia_kgm2()
        if not (i1 + i2 >= i3 and i2 + i3 >= i1 and i1 + i3 >= i2):
            raise ValueError(
                f"{cls}.inertia principal moments = ({i1:.4g}, {i2:.4g}, {i3:.4g}) kg m^2: "
                "must satisfy the triangle inequality (each <= sum of the other two)")
        missing = [k for k in COEFFICIENT_NAMES if k not in self.coefficients]
        if missing:
            raise ValueError(f"{cls}.coefficients missing {missing}: must hold all of {list(COEFFICIENT_NAMES)}")
        for k, v in self.coefficients.items():
            if k not in COEFFICIENT_NAMES:
                raise ValueError(f"{cls}.coefficients[{k!r}] = {v!r}: unknown coefficient, allowed: {list(COEFFICIENT_NAMES)}")
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise ValueError(f"{cls}.coefficients[{k!r}] = {v!r}: must be a finite number")
        for k, sign in _SIGNS.items():
            v = self.coefficients[k]
            ok = {">0": v > 0, "<0": v < 0, ">=0": v >= 0}[sign]
            if not ok:
                raise ValueError(f"{cls}.coefficients[{k!r}] = {v!r}: must be {sign} for a stable, controllable airframe")

    # derived quantities -------------------------------------------------
    @property
    def aspect_ratio(self) -> float:
        """b^2 / S."""
        return self.b_m * self.b_m / self.S_m2

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY_MPS2

    def principal_inertia_kgm2(self) -> tuple[float, float, float]:
        """Principal moments of the (x, z) inertia block and Jy [kg m^2]."""
        a, c, b = self.Jx_kgm2, self.Jz_kgm2, self.Jxz_kgm2
        mean, half = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
        return (mean - half, self.Jy_kgm2, mean + half)

    def static_margin_chords(self) -> float:
        """Static margin about the CG [chords] = -dCm/dalpha / CL_alpha at the CG."""
        k = self.coefficients
        dx_c = self.aero_ref_flu_m[0] / self.c_m
        return -(k["C_m_alpha"] + dx_c * k["C_L_alpha"]) / k["C_L_alpha"]

    def lift_curve_max(self) -> tuple[float, float]:
        """Maximum of the blended static lift curve CL(alpha): (CL_max, alpha at CL_max [rad])."""
        if "lift_max" not in self._cache:
            k = self.coefficients
            key = (self.stall_M, self.alpha0_rad, k["C_L_0"], k["C_L_alpha"])  # all the curve depends on
            best = _LIFT_MAX.get(key)
            if best is None:
                best = (-1.0, 0.0)
                for i in range(1, 1501):
                    a = i * (math.pi / 2) / 1500
                    cl = lift_coefficient_static(self, a)
                    if cl > best[0]:
                        best = (cl, a)
                _LIFT_MAX[key] = best
            self._cache["lift_max"] = best
        return self._cache["lift_max"]

    def stall_speed_mps(self, load_factor: float = 1.0) -> float:
        """Level-flight stall speed sqrt(2 n m g / (rho S CL_max)) of the model's own lift curve [m/s]."""
        cl_max, _ = self.lift_curve_max()
        return math.sqrt(2.0 * load_factor * self.weight_n / (self.rho_kgpm3 * self.S_m2 * cl_max))

    def stall_alpha_rad(self) -> float:
        """Angle of attack at the maximum of the blended lift curve [rad]."""
        return self.lift_curve_max()[1]


def _num(doc: Mapping[str, Any], key: str, where: str) -> float:
    if key not in doc:
        raise ValueError(f"Airframe.{where}{key} = <missing>: the coefficient file must give it")
    v = doc[key]
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise ValueError(f"Airframe.{where}{key} = {v!r}: must be a number")
    return float(v)


def _section(doc: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    sec = doc.get(key)
    if not isinstance(sec, Mapping):
        raise ValueError(f"Airframe.{key} = {sec!r}: must be an object in the coefficient file")
    return sec


def airframe_from_dict(doc: Mapping[str, Any], source_path: str = "") -> Airframe:
    """Build an Airframe from the parsed coefficient file (see coefficients.json)."""
    if not isinstance(doc, Mapping):
        raise ValueError(f"Airframe file {source_path!r} = {type(doc).__name__}: must be a JSON object")
    inertia = _section(doc, "inertia_frd_kgm2")
    geom = _section(doc, "geometry")
    stall = _section(doc, "stall")
    prop = _section(doc, "propulsion")
    lim = _section(doc, "surface_limits_rad")
    coeffs = _section(doc, "coefficients")
    ref = doc.get("aero_reference_point_flu_m", [0.0, 0.0, 0.0])
    if not isinstance(ref, (list, tuple)) or len(ref) != 3 or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in ref):
        raise ValueError(f"Airframe.aero_reference_point_flu_m = {ref!r}: must be a list of 3 numbers [m]")
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise ValueError(f"Airframe.name = {name!r}: must be a non-empty string")
    return Airframe(
        name=name,
        mass_kg=_num(doc, "mass_kg", ""),
        Jx_kgm2=_num(inertia, "Jx", "inertia_frd_kgm2."),
        Jy_kgm2=_num(inertia, "Jy", "inertia_frd_kgm2."),
        Jz_kgm2=_num(inertia, "Jz", "inertia_frd_kgm2."),
        Jxz_kgm2=_num(inertia, "Jxz", "inertia_frd_kgm2."),
        S_m2=_num(geom, "S_m2", "geometry."),
        b_m=_num(geom, "b_m", "geometry."),
        c_m=_num(geom, "c_m", "geometry."),
        aero_ref_flu_m=tuple(float(x) for x in ref),
        rho_kgpm3=_num(doc, "air_density_kgpm3", ""),
        oswald_e=_num(doc, "oswald_e", ""),
        stall_M=_num(stall, "M", "stall."),
        alpha0_rad=_num(stall, "alpha0_rad", "stall."),
        coefficients={k: (v if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
                      for k, v in coeffs.items()},
        S_prop_m2=_num(prop, "S_prop_m2", "propulsion."),
        C_prop=_num(prop, "C_prop", "propulsion."),
        k_motor_mps=_num(prop, "k_motor_mps", "propulsion."),
        elevator_max_rad=_num(lim, "elevator", "surface_limits_rad."),
        aileron_max_rad=_num(lim, "aileron", "surface_limits_rad."),
        rudder_max_rad=_num(lim, "rudder", "surface_limits_rad."),
        source_path=source_path,
    )


def available_airframes() -> list[str]:
    """Names of the airframe folders under models/aircraft that hold a coefficients.json."""
    root = models_dir() / "aircraft"
    return sorted(p.name for p in root.iterdir() if (p / "coefficients.json").is_file())


def load_airframe(name: str = "aerosonde4", path: str | Path | None = None) -> Airframe:
    """Load and validate an airframe by name (or from an explicit coefficient file path)."""
    if path is None:
        known = available_airframes()
        if name not in known:
            raise ValueError(f"Airframe.name = {name!r}: unknown airframe, allowed: {known}")
        path = models_dir() / "aircraft" / name / "coefficients.json"
    path = Path(path)
    text = path.read_text()
    key = (str(path), text)
    af = _LOADED.get(key)   # (an Airframe is frozen: the same file's text gives the same object)
    if af is None:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"Airframe file {str(path)!r} = malformed JSON ({exc}): must be a valid JSON object") from exc
        af = airframe_from_dict(doc, source_path=str(path))
        if len(_LOADED) < 32:
            _LOADED[key] = af
    return af


_LOADED: dict[tuple[str, str], Airframe] = {}   # load_airframe's parsed files, by (path, text)


def airframe_xml_path(name: str) -> Path:
    """The MJCF of the airframe alone: models/aircraft/<name>/<name>.xml."""
    load_airframe(name)  # validates the name
    return models_dir() / "aircraft" / name / f"{name}.xml"


def scene_xml_path(name: str) -> Path:
    """models/aircraft/<name>/scene.xml (airframe + ground + light)."""
    load_airframe(name)
    return models_dir() / "aircraft" / name / "scene.xml"


def find_airframe_body(model, body_name: str | None, prefix: str) -> int:
    """Id of the airframe body in a MuJoCo model: ``body_name``, else ``<prefix>airframe``, else the one body
    named ``airframe`` or ``.../airframe``."""

    if body_name is not None:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
        if bid < 0:
            raise ValueError(f"Runner.body_name = {body_name!r}: no such body in the model")
        return bid
    want = prefix + "airframe"
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, want)
    if bid >= 0:
        return bid
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, i) or "" for i in range(model.nbody)]
    hits = [i for i, nm in enumerate(names) if nm == "airframe" or nm.endswith("/airframe")]
    if len(hits) != 1:
        raise ValueError(f"Runner.body_name = None (prefix {prefix!r}): expected exactly one body named "
                         f"'airframe' or '<prefix>/airframe', found {[names[i] for i in hits]}")
    return hits[0]
