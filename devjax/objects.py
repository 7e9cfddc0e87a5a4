"""The object library: objects built from parameters, never hand-edited model files.

Shapes are chosen so that every pair in the world has a collision function in MJX's JAX
implementation: boxes, spheres, and cylinders as convex prism meshes (MJX has no
box-cylinder or cylinder-box pair, and both the table and the palm are boxes).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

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


# From easily graspable (4-6 cm) to too large for the hand (12 cm and more). The hand's
# grasp aperture (palm to curled fingertips) is about 7 cm.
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
