"""The object library: objects built from parameters, never hand-edited model files.

Shapes are chosen so that every pair in the world has a collision function in MJX's JAX
implementation: boxes, spheres, and cylinders as convex prism meshes (MJX has no
box-cylinder or cylinder-box pair, and both the table and the palm are boxes).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

Shape = Literal["box", "sphere", "cylinder"]
Pose = Literal["upright", "lying"]


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """One object of the library.

    Attributes:
      name: unique library name.
      shape: "box", "sphere" or "cylinder".
      size: full extents in metres: box (x, y, z); sphere (diameter,); cylinder
        (diameter, length).
      pose: "upright" or "lying" (cylinders lie with their axis along the world y axis, so
        a push along x rolls them).
      mass: kg.
      friction: sliding friction coefficient against everything it touches.
      yaw: degrees, the object's turn about the vertical axis as it is placed (a box at 45
        degrees shows the hand an edge; a lying cylinder at 90 lies along x and rolls under
        a push along y).
    """

    name: str
    shape: Shape
    size: tuple[float, ...]
    pose: Pose = "upright"
    mass: float = 0.1
    friction: float = 1.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        wanted = {"box": 3, "sphere": 1, "cylinder": 2}
        if self.shape not in wanted:
            raise ValueError(
                f"object {self.name!r}: shape must be one of {sorted(wanted)}, got {self.shape!r}"
            )
        if len(self.size) != wanted[self.shape]:
            raise ValueError(
                f"object {self.name!r}: a {self.shape} takes "
                f"{wanted[self.shape]} size values, got {len(self.size)}"
            )
        if not all(math.isfinite(s) and s > 0 for s in self.size):
            raise ValueError(f"object {self.name!r}: sizes must be finite and > 0, got {self.size}")
        if self.pose not in ("upright", "lying"):
            raise ValueError(f"object {self.name!r}: pose must be 'upright' or 'lying'")
        if self.pose == "lying" and self.shape != "cylinder":
            raise ValueError(f"object {self.name!r}: only cylinders can be 'lying'")
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"object {self.name!r}: mass must be > 0, got {self.mass}")
        if not (math.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"object {self.name!r}: friction must be > 0, got {self.friction}")
        if not (math.isfinite(self.yaw) and -180.0 <= self.yaw <= 180.0):
            raise ValueError(f"object {self.name!r}: yaw must be in [-180, 180] degrees")

    @property
    def body_extents(self) -> tuple[float, float, float]:
        """Full extents (x, y, z) before the yaw turn, metres."""
        if self.shape == "box":
            return (self.size[0], self.size[1], self.size[2])
        if self.shape == "sphere":
            return (self.size[0],) * 3
        d, length = self.size
        return (d, length, d) if self.pose == "lying" else (d, d, length)

    @property
    def extents(self) -> tuple[float, float, float]:
        """World-axis-aligned full extents (x, y, z) in the object's initial pose, metres
        (an upright cylinder's and a sphere's footprint do not change with the yaw)."""
        ex, ey, ez = self.body_extents
        if self.shape == "sphere" or (self.shape == "cylinder" and self.pose == "upright"):
            return (ex, ey, ez)
        c, s = abs(math.cos(math.radians(self.yaw))), abs(math.sin(math.radians(self.yaw)))
        return (c * ex + s * ey, s * ex + c * ey, ez)

    @property
    def quat(self) -> tuple[float, float, float, float]:
        """(w, x, y, z) orientation of the object's geom in its body: the yaw turn after
        laying a lying cylinder down (its axis from z to y)."""
        h = 0.5 * math.radians(self.yaw)
        yaw = (math.cos(h), 0.0, 0.0, math.sin(h))
        if self.pose != "lying":
            return yaw
        r = math.sqrt(0.5)  # +90 degrees about x
        w1, z1 = yaw[0], yaw[3]
        # yaw * lay, both unit quaternions: (w1, 0, 0, z1) (r, r, 0, 0)
        return (w1 * r, w1 * r, z1 * r, z1 * r)

    @property
    def half_height(self) -> float:
        """Height of the object's centre above the surface it rests on, metres."""
        return 0.5 * self.extents[2]

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _lib(*specs: ObjectSpec) -> dict[str, ObjectSpec]:
    return {s.name: s for s in specs}


# From easily graspable (4-6 cm: the closed fingers wrap them onto the palm) to too large
# for the hand (12 cm and more); what the hand holds of each: docs/stage1-findings.md,
# "A grasp that holds".
LIBRARY: dict[str, ObjectSpec] = _lib(
    ObjectSpec("box4", "box", (0.04, 0.04, 0.04), mass=0.06),
    ObjectSpec("box5", "box", (0.05, 0.05, 0.05), mass=0.10),
    ObjectSpec("box5_yaw45", "box", (0.05, 0.05, 0.05), mass=0.10, yaw=45.0),
    ObjectSpec("box6", "box", (0.06, 0.06, 0.06), mass=0.12),
    ObjectSpec("box8", "box", (0.08, 0.08, 0.08), mass=0.20),
    ObjectSpec("box10", "box", (0.10, 0.10, 0.10), mass=0.30),
    ObjectSpec("box14", "box", (0.14, 0.14, 0.14), mass=0.50),
    ObjectSpec("flatbox", "box", (0.10, 0.06, 0.03), mass=0.10),
    ObjectSpec("flatbox_yaw90", "box", (0.10, 0.06, 0.03), mass=0.10, yaw=90.0),
    ObjectSpec("tallbox", "box", (0.05, 0.05, 0.12), mass=0.15),
    ObjectSpec("longbox", "box", (0.12, 0.05, 0.05), mass=0.15),
    ObjectSpec("longbox_yaw90", "box", (0.12, 0.05, 0.05), mass=0.15, yaw=90.0),
    ObjectSpec("heavybox6", "box", (0.06, 0.06, 0.06), mass=0.60, friction=1.5),
    ObjectSpec("sphere4", "sphere", (0.04,), mass=0.05),
    ObjectSpec("sphere5", "sphere", (0.05,), mass=0.08),
    ObjectSpec("sphere6", "sphere", (0.06,), mass=0.10),
    ObjectSpec("sphere8", "sphere", (0.08,), mass=0.15),
    ObjectSpec("sphere10", "sphere", (0.10,), mass=0.25),
    ObjectSpec("sphere14", "sphere", (0.14,), mass=0.40),
    ObjectSpec("cyl5_up", "cylinder", (0.05, 0.08), mass=0.10),
    ObjectSpec("cyl7_up", "cylinder", (0.07, 0.10), mass=0.20),
    ObjectSpec("cyl10_up", "cylinder", (0.10, 0.12), mass=0.40),
    ObjectSpec("cyl5_lying", "cylinder", (0.05, 0.10), pose="lying", mass=0.10),
    ObjectSpec("cyl5_lying_yaw90", "cylinder", (0.05, 0.10), pose="lying", mass=0.10, yaw=90.0),
    ObjectSpec("cyl8_lying", "cylinder", (0.08, 0.14), pose="lying", mass=0.25),
    ObjectSpec("cyl8_lying_yaw90", "cylinder", (0.08, 0.14), pose="lying", mass=0.25, yaw=90.0),
)

# Stage II's default object set: every library object (shapes, sizes, orientations, one
# heavy box), so that pushing, grasping, rolling and falling off the table all occur.
STAGE2_OBJECTS: tuple[str, ...] = tuple(LIBRARY)


def get_object(name: str) -> ObjectSpec:
    """The library object called ``name``; ValueError naming the choices otherwise."""
    try:
        return LIBRARY[name]
    except KeyError:
        raise ValueError(
            f"unknown object {name!r}; the library has: {', '.join(sorted(LIBRARY))}"
        ) from None


# Random objects' cylinders take one of the library's cylinder meshes, (diameter, length):
# MJX compiles one function per mesh (its vertices are static), so a continuum of
# cylinders would compile once per object; boxes and spheres share one compile at any size.
CYLINDER_MESHES: tuple[tuple[float, float], ...] = tuple(
    sorted({o.size for o in LIBRARY.values() if o.shape == "cylinder"})
)
RANDOM_PREFIX = "rand"
_SHAPE_FAMILIES = (("box", "upright", 0.4), ("sphere", "upright", 0.2),
                   ("cylinder", "upright", 0.2), ("cylinder", "lying", 0.2))  # fmt: skip


def random_objects(n: int, seed: int = 0) -> tuple[ObjectSpec, ...]:
    """``n`` objects drawn from the library's span, reproducibly from ``seed``.

    Families: boxes 40 %, spheres 20 %, upright and lying cylinders 20 % each. Box sides:
    a base edge uniform in 3.5-14 cm times a factor in 0.5-1.5 per side (clipped to
    2.5-16 cm); sphere diameters uniform in 3.5-14 cm; cylinders one of CYLINDER_MESHES.
    Boxes and lying cylinders are turned by a yaw uniform in [-90, 90) degrees. Mass is a
    density uniform in 300-800 kg/m^3 times the volume (clipped to 0.03-0.6 kg), friction
    uniform in 0.7-1.3: both invisible to the camera, as on a real table.

    Names are ``rand{i:03d}-{shape}`` (``-lying`` for a lying cylinder): distinct from the
    library's, so both can be mixed in one object set.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"the number of random objects must be an int >= 0, got {n!r}")
    rng = np.random.default_rng([int(seed), 0x0B1EC7])
    probs = np.array([f[2] for f in _SHAPE_FAMILIES])
    out = []
    for i in range(n):
        shape, pose, _ = _SHAPE_FAMILIES[rng.choice(len(probs), p=probs)]
        yaw = 0.0
        if shape == "box":
            base = rng.uniform(0.035, 0.14)
            size = tuple(float(np.clip(base * rng.uniform(0.5, 1.5), 0.025, 0.16))
                         for _ in range(3))  # fmt: skip
            volume = size[0] * size[1] * size[2]
            yaw = float(rng.uniform(-90.0, 90.0))
        elif shape == "sphere":
            size = (float(rng.uniform(0.035, 0.14)),)
            volume = math.pi / 6 * size[0] ** 3
        else:
            size = CYLINDER_MESHES[rng.integers(len(CYLINDER_MESHES))]
            volume = math.pi / 4 * size[0] ** 2 * size[1]
            if pose == "lying":
                yaw = float(rng.uniform(-90.0, 90.0))
        mass = float(np.clip(rng.uniform(300.0, 800.0) * volume, 0.03, 0.6))
        friction = float(rng.uniform(0.7, 1.3))
        name = f"{RANDOM_PREFIX}{i:03d}-{shape}" + ("-lying" if pose == "lying" else "")
        size = tuple(round(s, 4) for s in size)
        out.append(
            ObjectSpec(name, shape, size, pose, round(mass, 4), round(friction, 3), round(yaw, 2))
        )
    return tuple(out)
