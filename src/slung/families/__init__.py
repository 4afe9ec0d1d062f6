"""Random scenario families and named, seeded suites.

A :class:`ForestFamily` draws a transport task: a team of n UAVs in an even formation
(azimuths ``alpha_0 + 2 pi i / n``) carries the payload from a start region on the -y side to a
goal region on the +y side, with obstacles placed at random in between by its ``layout``
(:mod:`slung.families.obstacle_layouts`: a forest of cylinders, boxes, a mix, a wall with a gap, an overhang,
cylinders crossing the corridor at constant velocity). Each draw comes from ``numpy.random.Generator`` only, and every returned scenario has
passed :meth:`Scenario.validate` (draws that fail are rejected and redrawn, from the same
generator, so the result is still a function of the seed).

A :class:`Suite` (a TOML file under ``envs/suites/``) fixes a family and the seed ranges of its
``train``, ``val`` and ``test`` splits, so every user draws the same problems:
``Suite.load("forest-3uav").scenario("test", 0)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from slung.choices import SPLITS
from slung.errors import SlungError, ValidationError
from slung.families.obstacle_layouts import LAYOUTS
from slung.infra.untrusted import parse_toml, read_text, short_repr
from slung.model.system import System
from slung.scenario import (
    MAX_OBSTACLES,
    MAX_UAVS,
    PLAUSIBLE,
    CableBody,
    Configuration,
    Limits,
    Scenario,
    scenario_dirs,
)

_MAX_DRAWS = 1000


@dataclass(frozen=True)
class ForestFamily:
    """Parameters of a cylinder-forest family. Ranges are ``(low, high)``, drawn uniformly.

    Lengths in m, masses in kg, angles in degrees (the ``_deg`` fields).
    """

    n: int = 3
    uav_mass: tuple[float, float] = (1.0, 1.4)
    payload_mass: tuple[float, float] = (0.1, 0.5)
    cable_length: tuple[float, float] = (1.3, 1.7)
    obstacle_count: tuple[int, int] = (5, 5)
    obstacle_radius: tuple[float, float] = (0.1, 0.2)
    obstacle_height: float = 2.0
    region_x: tuple[float, float] = (-2.2, 2.2)  # where obstacle centres may lie
    region_y: tuple[float, float] = (-0.9, 0.9)
    obstacle_spacing_min: float = 0.9  # between obstacle centres: keeps gaps a team can pass
    start_x: tuple[float, float] = (-0.5, 0.5)
    start_y: tuple[float, float] = (-2.0, -1.5)
    goal_x: tuple[float, float] = (-0.5, 0.5)
    goal_y: tuple[float, float] = (1.5, 2.0)
    payload_z: tuple[float, float] = (0.4, 0.9)
    formation_yaw_deg: tuple[float, float] = (0.0, 360.0)
    beta_deg: tuple[float, float] = (55.0, 65.0)
    range_deg: float = 5.0
    uav_separation_min: float = 0.9
    tilt_max_deg: float = 45.0
    payload_velocity_max: float = 0.8
    layout: str = "forest"  # slung.families.obstacle_layouts.LAYOUTS
    goal_z: tuple[float, float] | None = None  # goal payload heights (default: payload_z)
    gap_width: tuple[float, float] = (2.0, 2.5)  # layout "wall": width of the gap (m)
    wall_thickness: float = 0.2  # layouts "wall" and "overhang": depth along y (m)
    overhang_base: tuple[float, float] = (2.1, 2.5)  # layout "overhang": height of its underside (m)
    # layout "crossing" (slung.families.obstacle_layouts.crossing): how many of the obstacles move, their speed (m/s),
    # their heading off square to the start-goal line (deg), where along the line they cross it
    # (fraction) and when (x the straight-line time to there)
    crossing_count: tuple[int, int] = (1, 3)
    crossing_speed: tuple[float, float] = (0.2, 0.6)
    crossing_angle_deg: float = 20.0
    crossing_at: tuple[float, float] = (0.35, 0.65)
    crossing_pace: tuple[float, float] = (1.0, 1.6)
    # what the first plan believes of the moving obstacles: each one's velocity times this factor
    # (1: the truth; 0: standing still where it is at t = 0: the ambush suites; Suite.believed)
    believed_speed: float = 1.0
    lane_width: float = 0.0  # layout "ambush": m from the straight start-goal line kept free of standing cylinders

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, int) or not 2 <= self.n <= MAX_UAVS:
            raise ValidationError("family.n", f"needs an integer 2 <= n <= {MAX_UAVS}, got {self.n!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("n", "layout") or (f.name == "goal_z" and value is None):
                continue  # n and layout are checked on their own; goal_z None: the payload heights
            if isinstance(f.default, tuple) or f.name == "goal_z":
                if not isinstance(value, (tuple, list)) or len(value) != 2:
                    raise ValidationError(f"family.{f.name}", f"needs [low, high], got {value!r}")
                low, high = (_family_number(f"family.{f.name}[{i}]", v) for i, v in enumerate(value))
                if low > high:
                    raise ValidationError(f"family.{f.name}", f"needs [low, high] with low <= high, got {value}")
                object.__setattr__(self, f.name, (low, high))
            else:
                object.__setattr__(self, f.name, _family_number(f"family.{f.name}", value))
        count = self.obstacle_count
        if not all(float(c).is_integer() for c in count) or count[0] < 0 or count[1] > MAX_OBSTACLES:
            raise ValidationError("family.obstacle_count", f"needs integers 0 <= low <= high <= {MAX_OBSTACLES}, "
                                  f"got {list(count)}")
        object.__setattr__(self, "obstacle_count", (int(count[0]), int(count[1])))
        movers = self.crossing_count
        if not all(float(c).is_integer() for c in movers) or movers[0] < 0 or movers[1] > MAX_OBSTACLES:
            raise ValidationError("family.crossing_count", f"needs integers 0 <= low <= high <= {MAX_OBSTACLES}, "
                                  f"got {list(movers)}")
        object.__setattr__(self, "crossing_count", (int(movers[0]), int(movers[1])))
        if not (self.crossing_speed[0] >= 0 and self.crossing_speed[1] <= PLAUSIBLE["obstacle_speed"][1]):
            raise ValidationError("family.crossing_speed", f"needs speeds within {list(PLAUSIBLE['obstacle_speed'])} m/s, "
                                  f"got {list(self.crossing_speed)}")
        if not 0.0 <= self.believed_speed <= 1.0:
            raise ValidationError("family.believed_speed", f"needs a factor in [0, 1], got {self.believed_speed!r}")
        if self.layout not in LAYOUTS:
            raise ValidationError("family.layout", f"must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")

    def __repr__(self) -> str:
        # the layout fields only where they differ from the default: a scenario's ``source``
        # names its family, and the forest suites' scenarios must stay byte for byte the same
        shown = [f for f in fields(self) if f.name not in _LAYOUT_FIELDS or getattr(self, f.name) != f.default]
        return f"ForestFamily({', '.join(f'{f.name}={getattr(self, f.name)!r}' for f in shown)})"

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ForestFamily:
        if not isinstance(data, dict):
            raise ValidationError("family", f"must be a table, got {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        for key in data:
            if key not in names:
                raise ValidationError(f"family.{key}", f"unknown key; allowed: {', '.join(sorted(names))}")
        kwargs: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**kwargs)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items() if v is not None}


_LAYOUT_FIELDS = ("layout", "goal_z", "gap_width", "wall_thickness", "overhang_base", "crossing_count",
                  "crossing_speed", "crossing_angle_deg", "crossing_at", "crossing_pace", "believed_speed", "lane_width")


def _family_number(where: str, value: Any) -> float | int:
    """A finite number of a family field, within 10^4 in magnitude (the scenario's coordinates' range)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValidationError(where, f"must be a number, got {type(value).__name__} {short_repr(value)}")
    if not (abs(value) <= 1e4):  # NaN fails too; a huge int compares without a float conversion
        raise ValidationError(where, f"must be a finite number within [-1e4, 1e4], got {short_repr(value)}")
    return value


def sample(family: ForestFamily, rng: np.random.Generator, *, name: str = "forest") -> Scenario:
    """Draw one valid scenario from ``family`` with ``rng``.

    Raises:
        SlungError: if no valid scenario is found in 1000 draws (the family is too dense).
    """
    for _ in range(_MAX_DRAWS):
        scenario = _draw(family, rng, name)
        try:
            return scenario.validate()
        except ValidationError:
            continue
    raise SlungError(f"family {family} produced no valid scenario in {_MAX_DRAWS} draws; make it sparser")


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _draw(family: ForestFamily, rng: np.random.Generator, name: str) -> Scenario:
    n = family.n
    system = System(
        uav_mass=tuple(_uniform(rng, family.uav_mass) for _ in range(n)),
        payload_mass=_uniform(rng, family.payload_mass),
        cable_length=tuple(_uniform(rng, family.cable_length) for _ in range(n)),
    )
    yaw = math.radians(_uniform(rng, family.formation_yaw_deg))
    alpha = tuple(math.remainder(yaw + 2.0 * math.pi * i / n, 2.0 * math.pi) for i in range(n))
    beta = tuple(math.radians(_uniform(rng, family.beta_deg)) for _ in range(n))
    start = Configuration((_uniform(rng, family.start_x), _uniform(rng, family.start_y),
                           _uniform(rng, family.payload_z)), alpha, beta)
    goal = Configuration((_uniform(rng, family.goal_x), _uniform(rng, family.goal_y),
                          _uniform(rng, family.goal_z or family.payload_z)), alpha, beta)
    count = int(rng.integers(family.obstacle_count[0], family.obstacle_count[1] + 1))
    half = math.radians(family.range_deg)
    task = Scenario(
        name=name,
        system=system,
        start=start,
        goal=goal,
        alpha_range=(half,) * n,
        beta_range=(half,) * n,
        limits=Limits(tilt_max=math.radians(family.tilt_max_deg),
                      payload_velocity_max=(family.payload_velocity_max,) * 3,
                      uav_separation_min=family.uav_separation_min),
        body=CableBody(),
        source=f"drawn from {family}",
    )
    return task.replace(obstacles=LAYOUTS[family.layout](family, rng, count, task))


_SUITE_KEYS = {"name", "description", "seed", "splits", "family"}


@dataclass(frozen=True)
class Suite:
    """A named family with fixed seed ranges per split (``[first, stop)`` of scenario indices)."""

    name: str
    family: ForestFamily
    seed: int
    splits: dict[str, tuple[int, int]]
    description: str = ""

    @classmethod
    def load(cls, name_or_path: str | Path) -> Suite:
        """Load by shipped name (``"forest-3uav"``) or by path to a suite TOML file.

        Raises:
            SlungError: no such suite, or the path is unreadable; ValidationError naming the field
            for a malformed file.
        """
        if not isinstance(name_or_path, (str, Path)):
            raise ValidationError("suite", f"must be a suite name or path, got {type(name_or_path).__name__}")
        path = Path(name_or_path)
        if not path.exists():
            candidates = [d / "suites" / f"{name_or_path}.toml" for d in scenario_dirs()]
            found = [c for c in candidates if c.exists()]
            if not found:
                raise SlungError(f"no suite named {name_or_path!r}; shipped: {', '.join(shipped_suites())}")
            path = found[0]
        return cls.from_dict(parse_toml(read_text(path, "suite"), "suite", str(path)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Suite:
        """A suite from the tables of its TOML file; errors name the field."""
        for key in data:
            if key not in _SUITE_KEYS:
                raise ValidationError(key, f"unknown key in suite file; allowed: {', '.join(sorted(_SUITE_KEYS))}")
        for key in ("name", "seed", "splits", "family"):
            if key not in data:
                raise ValidationError(key, "is required in a suite file")
        for key in ("name", "description"):
            if not isinstance(data.get(key, ""), str):
                raise ValidationError(key, f"must be a string, got {type(data[key]).__name__}")
        seed = data["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ValidationError("seed", f"must be an integer in [0, 2^63), got {seed!r}")
        if not isinstance(data["splits"], dict) or not data["splits"]:
            raise ValidationError("splits", f"needs a table of one or more of {', '.join(SPLITS)}, "
                                  f"got {data['splits']!r:.80}")
        splits = {}
        for split, bounds in data["splits"].items():
            if split not in SPLITS:
                raise ValidationError(f"splits.{split}", f"unknown split; allowed: {', '.join(SPLITS)}")
            if not (isinstance(bounds, list) and len(bounds) == 2
                    and all(isinstance(b, int) and not isinstance(b, bool) for b in bounds)
                    and 0 <= bounds[0] < bounds[1] <= 2**62):
                raise ValidationError(f"splits.{split}", f"needs [first, stop] integers with 0 <= first < stop, "
                                      f"got {bounds!r}")
            splits[split] = (bounds[0], bounds[1])
        return cls(data["name"], ForestFamily.from_dict(data["family"]), seed, splits, data.get("description", ""))

    def indices(self, split: str) -> range:
        """Scenario indices of ``split``."""
        if split not in self.splits:
            raise ValidationError("split", f"must be one of {sorted(self.splits)}, got {split!r}")
        return range(*self.splits[split])

    def scenario(self, split: str, index: int) -> Scenario:
        """The ``index``-th scenario of ``split`` (0-based within the split); same on every machine."""
        indices = self.indices(split)
        if not 0 <= index < len(indices):
            raise ValidationError("index", f"split {split!r} has {len(indices)} scenarios, got {index}")
        global_index = indices[index]
        rng = np.random.default_rng([self.seed, global_index])
        return sample(self.family, rng, name=f"{self.name}/{split}/{index}")

    @property
    def surprising(self) -> bool:
        """Whether the first plan of this suite's scenarios is made in a world other than the
        one flown (``family.believed_speed`` < 1 and moving obstacles: the ambush suites)."""
        return self.family.believed_speed < 1.0 and self.family.layout in ("crossing", "ambush") \
            and self.family.crossing_count[1] > 0

    def believed(self, split: str, index: int) -> Scenario:
        """The world the first plan of scenario ``index`` of ``split`` is made in:
        :meth:`scenario` (the true world, the one flown) as it is believed before flight, every
        moving obstacle at ``family.believed_speed`` x its velocity (:func:`believed_world`).
        The true scenario itself when the belief is the truth."""
        return believed_world(self.scenario(split, index), self.family.believed_speed)


def believed_world(scenario: Scenario, speed_factor: float) -> Scenario:
    """``scenario`` as a planner that misjudges its moving obstacles believes it: each one
    where it is at t = 0, moving at ``speed_factor`` x its velocity (0: standing still). Plan
    in this world, fly in ``scenario``: ``slung.plan(believed_world(truth, 0))`` flown by
    ``slung.Replanner(truth, plan, dt, ReplanOptions(obstacles="constant-velocity"))`` (the
    re-planner sees the true obstacles move and estimates their velocity; the first plan
    does not)."""
    if isinstance(speed_factor, bool) or not isinstance(speed_factor, (int, float)) or not math.isfinite(speed_factor):
        raise ValidationError("speed_factor", f"must be a finite number, got {speed_factor!r}")
    if speed_factor == 1.0 or not scenario.moving:
        return scenario
    obstacles = tuple(replace(o, velocity=_scaled(o.velocity, float(speed_factor))) if o.moving else o
                      for o in scenario.obstacles)
    return scenario.replace(obstacles=obstacles, source=f"{scenario.source} (believed: moving obstacles at "
                                                        f"{speed_factor:g} x their speed)")


def shipped_suites() -> list[str]:
    return sorted({p.stem for d in scenario_dirs() for p in (d / "suites").glob("*.toml")})


def _scaled(velocity: tuple[float, float, float], factor: float) -> tuple[float, float, float]:
    """``velocity`` (m/s) times ``factor``."""
    vx, vy, vz = velocity
    return (factor * vx, factor * vy, factor * vz)
