"""The swipe world, built in code: a finite table, a tactile hand on a Cartesian mount, and
one object or a scene of up to MAX_OBJECTS objects.

Frames. World z is up and the table top is at z = ``table_top``. The robot stands at -x and
reaches along +x (the paper's shoulder-to-wrist direction), so "back" is -x and "right" is
-y: the swipe's ``init`` offset (-0.10, -0.10, +0.05) is back-right of the object and above.

The hand frame: x points along the fingers (+x world, fixed), z is the palm normal, tilted
``tilt_deg`` below the horizontal towards +y (the side the object is approached from), and
its origin is the hand's reference point (the centre of the palm surface, or a point
``reference_offset`` out along the palm normal from it), at which the
swipe's offsets are measured and which the mount's x, y, z slides carry directly (the slide
coordinates are the reference point's world position).

Collision groups, set with contype/conaffinity bits, decide which pairs exist at all (the
same filtering serves MJX, which evaluates every pair it is given): the hand never touches
itself, objects touch everything, the floor touches only objects, and the hand touches the
table only if ``hand_table_contact``.

Scenes. A world's objects are an ``ObjectSpec`` (one object) or a tuple of them (K objects,
``scene_objects``). Object 0 is named ``object`` (its body, free joint, geom and sensors
carry the names a one-object world always had, so that world's model is unchanged); object
k >= 1 is ``object{k}``. Every object collides with every other, the table, the floor, the
hand and the forearm.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from devjax.world.objects import ObjectSpec

# The table is WORLD; the floor has a bit of its own so that only objects (which may fall off
# the table) can touch it: the hand never reaches it, and MJX would otherwise evaluate 16
# hand-floor pairs every step.
_WORLD_BIT, _OBJECT_BIT, _HAND_BIT, _FLOOR_BIT = 1, 2, 4, 8

# The most objects a world holds (the perception keeps as many components per image).
MAX_OBJECTS = 4

Scene = ObjectSpec | tuple[ObjectSpec, ...]


def scene_objects(scene: Scene | Sequence[ObjectSpec]) -> tuple[ObjectSpec, ...]:
    """The K objects of a world: ``(obj,)`` for one object, else the scene's, checked."""
    objs = (scene,) if isinstance(scene, ObjectSpec) else tuple(scene)
    if not 1 <= len(objs) <= MAX_OBJECTS:
        raise ValueError(f"a world holds 1 to {MAX_OBJECTS} objects, got {len(objs)}")
    if not all(isinstance(o, ObjectSpec) for o in objs):
        raise ValueError("a scene is a sequence of ObjectSpec")
    return objs


def object_name(k: int) -> str:
    """The body, joint and geom name of a world's object k."""
    return "object" if k == 0 else f"object{k}"


@dataclasses.dataclass(frozen=True)
class HandConfig:
    """Geometry, actuation and sensing of the hand. Lengths in metres, angles in radians."""

    palm_half: tuple[float, float, float] = (0.045, 0.040, 0.012)
    # The reference point (where swipe offsets are measured) sits this far out along the
    # palm normal from the palm surface's centre: 0 is the palm centre itself.
    reference_offset: float = 0.03
    tilt_deg: float = 30.0
    finger_offsets: tuple[float, ...] = (-0.030, -0.010, 0.010, 0.030)
    # Fingers long enough to wrap a 5-6 cm object onto the palm, and a thumb that reaches
    # across to them: shorter ones held a grasped box in a pinch of fingertips and thumb,
    # 1-2 cm off the palm (docs/stage1-findings.md, "A grasp that holds").
    finger_lengths: tuple[float, ...] = (0.050, 0.040, 0.030)
    finger_radius: float = 0.009
    thumb_lengths: tuple[float, ...] = (0.045, 0.035)
    thumb_radius: float = 0.010
    # Finger joint targets at full flexion (per phalanx) and the thumb's when open / closed.
    # The fingers stop where the object blocks them; targets this deep let them wrap a
    # 4 cm box too (docs/stage1-findings.md, "A grasp that holds").
    finger_closed: tuple[float, ...] = (1.4, 1.4, 1.2)
    thumb_open: tuple[float, ...] = (0.9, 0.0)
    thumb_closed: tuple[float, ...] = (1.8, 0.8)
    finger_kp: float = 1.0  # N m / rad, one actuator per joint, one shared command
    finger_damping: float = 0.02
    finger_armature: float = 0.001
    forearm_length: float = 0.25
    forearm_radius: float = 0.035
    mount_kp: float = 3000.0  # N / m
    mount_kv: float = 120.0  # N s / m, about critical for the hand's 1 kg
    palm_mass: float = 0.3
    phalanx_mass: float = 0.02
    forearm_mass: float = 0.5
    friction: float = 1.5
    # Seconds for the flexion command to travel from open to closed (or back).
    flex_time: float = 0.25
    # Proximity touch: the palm's zone is the central part of its inner face, this
    # fraction of the face's extent along the fingers (x) and across them (y): "in the
    # palm", where the paper's emulation compared the object's position with the palm's
    # (its centre, the arm's end effector). An object met at the palm's rim is not in it,
    # and a reflex grasp taken there cannot hold (docs/stage1-findings.md).
    palm_pad: tuple[float, float] = (0.5, 0.5)

    def __post_init__(self) -> None:
        if len(self.finger_closed) != len(self.finger_lengths):
            raise ValueError(
                "hand.finger_closed needs one angle per finger phalanx (one per "
                f"finger_lengths entry: {len(self.finger_lengths)})"
            )
        if len(self.thumb_open) != len(self.thumb_lengths) or len(self.thumb_closed) != len(
            self.thumb_lengths
        ):
            raise ValueError(
                "hand.thumb_open/thumb_closed need one angle per thumb phalanx (one per "
                f"thumb_lengths entry: {len(self.thumb_lengths)})"
            )
        if not -90.0 <= self.tilt_deg <= 90.0:
            raise ValueError(f"hand.tilt_deg must be in [-90, 90], got {self.tilt_deg}")
        if self.flex_time <= 0:
            raise ValueError("hand.flex_time must be > 0")
        if len(self.palm_pad) != 2 or not all(0.0 < f <= 1.0 for f in self.palm_pad):
            raise ValueError(f"hand.palm_pad must be two fractions in (0, 1], got {self.palm_pad}")


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """The scene and the physics options. Every default of the world lives here."""

    hand: HandConfig = dataclasses.field(default_factory=HandConfig)
    table_half: tuple[float, float] = (0.35, 0.30)
    table_thickness: float = 0.04
    table_top: float = 0.0
    floor_depth: float = 0.75  # the floor is this far below the table top
    table_friction: float = 0.6
    # Objects are placed uniformly at random in this area (x, y) centred on the table.
    placement_area: tuple[float, float] = (0.20, 0.10)
    hand_table_contact: bool = True
    # The commanded reference point is kept this high above the table top (the robot knows
    # where the table is): it stops the mount from driving the palm into the table.
    min_reference_height: float = 0.035
    # Touch, sensed once per control step (devjax/engine/touch.py). "proximity", the
    # paper's emulation (Section III-A.1): a zone reads 1 when the object's surface is
    # within touch_distance (m) of the zone's surface at the end of the step. "force": a
    # zone reads 1 when its largest contact normal force with the object over the step
    # exceeds tactile_threshold (N). Why 5 mm: docs/measured-choices.md, "Touch".
    touch: str = "proximity"
    touch_distance: float = 0.005
    tactile_threshold: float = 0.05
    timestep: float = 0.002
    control_dt: float = 0.02  # 50 Hz
    duration: float = 4.0
    integrator: str = "implicitfast"
    solver: str = "Newton"
    # Solver iterations, chosen by measurement (docs/measured-choices.md, "Physics"): MJX
    # pays every line-search iteration for every world (a fixed-length scan) and its
    # vmapped Newton loop runs until the slowest world is done, while MuJoCo C stops both
    # early; these are the fewest that keep the CPU engine's contact patterns.
    iterations: int = 6
    ls_iterations: int = 8
    # Pyramidal, not elliptic: both give the CPU engine the same pattern fractions, and
    # MJX's Newton solver builds the elliptic cone's Hessian contact by contact, far slower
    # per step (docs/measured-choices.md, "Physics").
    cone: str = "pyramidal"
    impratio: float = 10.0
    # MJX contact budget (MuJoCo C ignores both): keep at most this many contacts, the
    # deepest, of all candidates each step / this many geom pairs per collision function,
    # nearest first (None: all). 16 contacts keep MJX's contact patterns those of MuJoCo C
    # at a fraction of the cost; pair culling stays off, because it ranks by bounding
    # sphere and the table's puts hand-table pairs first (docs/measured-choices.md).
    max_contact_points: int | None = 16
    max_geom_pairs: int | None = None
    prism_sides: int = 16  # cylinders are convex prisms of this many sides

    def __post_init__(self) -> None:
        for name in ("timestep", "control_dt", "duration"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"world.{name} must be finite and > 0, got {getattr(self, name)}")
        ratio = self.control_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-6 or ratio < 1:
            raise ValueError("world.control_dt must be a whole multiple of world.timestep")
        steps = self.duration / self.control_dt
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError("world.duration must be a whole multiple of world.control_dt")
        if self.touch not in ("proximity", "force"):
            raise ValueError(f"world.touch must be 'proximity' or 'force', got {self.touch!r}")
        if not (math.isfinite(self.touch_distance) and 0.0 <= self.touch_distance <= 0.05):
            raise ValueError("world.touch_distance must be in [0, 0.05] m")
        if self.tactile_threshold < 0:
            raise ValueError("world.tactile_threshold must be >= 0")
        if self.prism_sides < 6:
            raise ValueError("world.prism_sides must be >= 6")
        if self.cone not in ("pyramidal", "elliptic"):
            raise ValueError(f"world.cone must be 'pyramidal' or 'elliptic', got {self.cone!r}")
        for name in ("max_contact_points", "max_geom_pairs"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise ValueError(f"world.{name} must be None or a positive integer, got {v!r}")

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.control_dt / self.timestep))

    @property
    def n_control(self) -> int:
        """Control steps (and tactile samples) per swipe: T."""
        return int(round(self.duration / self.control_dt))


# Each tactile sensor reports the largest contact force (normal component first) between
# its part of the hand and the object.
_SENSE = 'data="force" reduce="maxforce" num="1"'


def hand_rotation(tilt_deg: float) -> np.ndarray:
    """Rotation matrix hand -> world: columns are the hand's x (pointing), y, z (palm normal)."""
    t = math.radians(tilt_deg)
    x = np.array([1.0, 0.0, 0.0])
    z = np.array([0.0, math.cos(t), -math.sin(t)])
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def _quat(rot: np.ndarray) -> str:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.reshape(-1))
    return " ".join(f"{v:.9g}" for v in q)


def _v(*xs: float) -> str:
    return " ".join(f"{x:.9g}" for x in xs)


def _finger_xml(
    name: str,
    base: tuple[float, float, float],
    direction: float,
    lengths: tuple[float, ...],
    radius: float,
    mass: float,
    axis: str,
    limits: tuple[float, ...],
) -> str:
    """A serial chain of capsule phalanges along hand x (direction +1) or -x (-1)."""
    xml, close = "", ""
    pos = base
    for i, (length, hi) in enumerate(zip(lengths, limits, strict=True)):
        body = f"{name}_{i + 1}"
        xml += (
            f'<body name="{body}" pos="{_v(*pos)}" gravcomp="1">'
            f'<joint name="{body}" axis="{axis}" range="{_v(-0.2, hi + 0.3)}" class="finger"/>'
            f'<geom name="{body}" type="capsule" fromto="0 0 0 {_v(direction * length, 0, 0)}" '
            f'size="{radius:.9g}" mass="{mass:.9g}" class="hand"/>'
        )
        close += "</body>"
        pos = (direction * length, 0.0, 0.0)
    return xml + close


def _object_xml(obj: ObjectSpec, cfg: WorldConfig, slot: int = 0) -> tuple[str, str]:
    """(asset xml, body xml) of object ``slot``, its centre at (0, 0.15 slot) on the table
    before placement (start poses place it)."""
    name = object_name(slot)
    touches = _WORLD_BIT | _OBJECT_BIT | _HAND_BIT | _FLOOR_BIT
    common = (
        f'mass="{obj.mass:.9g}" friction="{_v(obj.friction, 0.005, 0.0001)}" '
        f'contype="{_OBJECT_BIT}" conaffinity="{touches}" '
        f'condim="4" rgba="0.85 0.45 0.15 1"'
    )
    asset = ""
    quat = f' quat="{_v(*obj.quat)}"' if obj.quat != (1.0, 0.0, 0.0, 0.0) else ""
    if obj.shape == "box":
        half = _v(*(0.5 * s for s in obj.size))
        geom = f'<geom name="{name}" type="box" size="{half}"{quat} {common}/>'
    elif obj.shape == "sphere":
        geom = f'<geom name="{name}" type="sphere" size="{0.5 * obj.size[0]:.9g}" {common}/>'
    else:
        r, h = 0.5 * obj.size[0], 0.5 * obj.size[1]
        k = np.arange(cfg.prism_sides)
        ang = 2 * np.pi * k / cfg.prism_sides
        # Circumscribe the circle so the prism's flats touch the cylinder's radius mid-way.
        rc = r / math.cos(math.pi / cfg.prism_sides) ** 0.5
        ring = np.stack([rc * np.cos(ang), rc * np.sin(ang)], axis=1)
        verts = np.concatenate([np.c_[ring, np.full(len(k), -h)], np.c_[ring, np.full(len(k), h)]])
        asset = f'<mesh name="{name}_mesh" vertex="{_v(*verts.reshape(-1))}"/>'
        geom = f'<geom name="{name}" type="mesh" mesh="{name}_mesh"{quat} {common}/>'
    z = cfg.table_top + obj.half_height
    pos = f"0 {0.15 * slot:.9g} {z:.9g}" if slot else f"0 0 {z:.9g}"
    body = f'<body name="{name}" pos="{pos}"><freejoint name="{name}"/>{geom}</body>'
    return asset, body


def world_xml(cfg: WorldConfig, scene: Scene) -> str:
    """MJCF of the swipe world with one object or a scene of K objects (``scene_objects``)."""
    objs = scene_objects(scene)
    h = cfg.hand
    px, py, pz = h.palm_half
    zb = -pz - h.reference_offset  # hand-frame z of the palm's mid-plane
    hand_aff = _OBJECT_BIT | (_WORLD_BIT if cfg.hand_table_contact else 0)
    table_aff = _OBJECT_BIT | (_HAND_BIT if cfg.hand_table_contact else 0)
    rot = hand_rotation(h.tilt_deg)
    fingers = "".join(
        _finger_xml(
            f"finger{i}",
            (px, y, zb),
            +1.0,
            h.finger_lengths,
            h.finger_radius,
            h.phalanx_mass,
            "0 -1 0",
            h.finger_closed,
        )
        for i, y in enumerate(h.finger_offsets)
    )
    # The thumb sits at the back edge of the palm and points backwards; flexing it swings it
    # through the palm normal towards the fingers, so an object is held between fingers and
    # thumb. Its open pose is already part-flexed so it clears the forearm.
    thumb = _finger_xml(
        "thumb",
        (-px + 0.012, 0.0, zb),
        -1.0,
        h.thumb_lengths,
        h.thumb_radius,
        h.phalanx_mass,
        "0 1 0",
        h.thumb_closed,
    )
    parts = [_object_xml(o, cfg, k) for k, o in enumerate(objs)]
    asset, obj_body = "".join(a for a, _ in parts), "".join(b for _, b in parts)
    fa = h.forearm_radius
    forearm_from = (-px, 0.0, zb - 0.6 * fa)
    forearm_to = (-px - h.forearm_length, 0.0, zb - 0.6 * fa)
    actuators = "".join(
        f'<position name="mount_{a}" joint="mount_{a}" kp="{h.mount_kp:.9g}" kv="{h.mount_kv:.9g}" '
        f'ctrlrange="-2 2"/>'
        for a in "xyz"
    )
    flex_joints = [
        f"finger{i}_{j + 1}"
        for i in range(len(h.finger_offsets))
        for j in range(len(h.finger_lengths))
    ]
    flex_joints += [f"thumb_{j + 1}" for j in range(len(h.thumb_lengths))]
    actuators += "".join(
        f'<position name="{j}" joint="{j}" kp="{h.finger_kp:.9g}" ctrlrange="-0.5 3"/>'
        for j in flex_joints
    )
    # Force touch: geom-matched contact sensors (MJX supports geom matching, not body or
    # subtree). Proximity touch: every zone geom's pose in each object's body frame, from
    # which engine/touch.py computes the distance. Only the sensing that runs is built.
    zones = ["palm", *flex_joints]
    tactile = ""
    for k in range(len(objs)):
        name, tag = object_name(k), "" if k == 0 else str(k)
        if cfg.touch == "force":
            tactile += "".join(
                f'<contact name="touch{tag}_{g}" geom1="{g}" geom2="{name}" {_SENSE}/>'
                for g in zones
            )
        else:
            ref = f'reftype="xbody" refname="{name}"'
            tactile += "".join(
                f'<framepos name="near{tag}_{g}_pos" objtype="geom" objname="{g}" {ref}/>'
                f'<framequat name="near{tag}_{g}_quat" objtype="geom" objname="{g}" {ref}/>'
                for g in zones
            )
    tx, ty = cfg.table_half
    budget = "".join(
        f'<numeric name="{name}" data="{v}"/>'
        for name, v in (
            ("max_contact_points", cfg.max_contact_points),
            ("max_geom_pairs", cfg.max_geom_pairs),
        )
        if v is not None
    )
    custom = f"<custom>{budget}</custom>" if budget else ""
    return f"""<mujoco model="devjax_swipe">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{cfg.timestep:.9g}" integrator="{cfg.integrator}" solver="{cfg.solver}"
          iterations="{cfg.iterations}" ls_iterations="{cfg.ls_iterations}" cone="{cfg.cone}"
          impratio="{cfg.impratio:.9g}"/>
  {custom}
  <default>
    <default class="hand">
      <geom contype="{_HAND_BIT}" conaffinity="{hand_aff}" condim="4"
            friction="{_v(h.friction, 0.005, 0.0001)}" rgba="0.75 0.75 0.8 1"/>
    </default>
    <default class="finger">
      <joint damping="{h.finger_damping:.9g}" armature="{h.finger_armature:.9g}"/>
    </default>
  </default>
  <asset>{asset}</asset>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 {cfg.table_top - cfg.floor_depth:.9g}"
          contype="{_FLOOR_BIT}" conaffinity="{_OBJECT_BIT}" rgba="0.3 0.3 0.3 1"/>
    <geom name="table" type="box" size="{_v(tx, ty, 0.5 * cfg.table_thickness)}"
          pos="0 0 {cfg.table_top - 0.5 * cfg.table_thickness:.9g}"
          friction="{_v(cfg.table_friction, 0.005, 0.0001)}"
          contype="{_WORLD_BIT}" conaffinity="{table_aff}" rgba="0.55 0.4 0.3 1"/>
    <body name="mount" pos="0 0 0" gravcomp="1">
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <joint name="mount_x" type="slide" axis="1 0 0" range="-2 2"/>
      <joint name="mount_y" type="slide" axis="0 1 0" range="-2 2"/>
      <joint name="mount_z" type="slide" axis="0 0 1" range="-2 2"/>
      <body name="palm" quat="{_quat(rot)}" gravcomp="1">
        <site name="reference" pos="0 0 0" size="0.005"/>
        <geom name="palm" type="box" size="{_v(px, py, pz)}" pos="0 0 {zb:.9g}"
              mass="{h.palm_mass:.9g}" class="hand"/>
        <geom name="forearm" type="capsule" fromto="{_v(*forearm_from, *forearm_to)}"
              size="{fa:.9g}" mass="{h.forearm_mass:.9g}" class="hand"/>
        {fingers}
        {thumb}
      </body>
    </body>
    {obj_body}
  </worldbody>
  <actuator>{actuators}</actuator>
  <sensor>{tactile}</sensor>
</mujoco>"""


def build_model(cfg: WorldConfig, scene: Scene) -> mujoco.MjModel:
    """Compile the world with one object or a scene into an MjModel. Every hand body is
    gravity-compensated: the mount carries the hand's weight, as the robot arm does."""
    return mujoco.MjModel.from_xml_string(world_xml(cfg, scene))


@dataclasses.dataclass(frozen=True)
class WorldIndex:
    """Addresses into qpos/qvel/ctrl/sensordata that the engines need (the same for every
    world of a given number of objects K).

    Attributes:
      mount_qpos: qpos address of mount x, y, z (3,): the reference point's world position.
      object_qpos: qpos address of object 0's free joint (7: position, quaternion).
      object_qvel: qvel address of object 0's free joint (6).
      objects_qpos, objects_qvel: the same for each of the K objects (K,).
      mount_ctrl: ctrl indices of the mount actuators (3,).
      flex_ctrl: ctrl indices of the finger/thumb actuators (F,).
      flex_qpos: qpos addresses of the joints those actuators drive (F,).
      flex_open, flex_closed: actuator targets for the open and the closed hand (F,).
      zone_geoms: geom ids of the tactile zones (1 + F,): the palm, then the phalanges in
        flex order (thumb included).
      object_geoms: geom id of each object (K,).
      palm_sensor: sensordata address of the palm's normal force against each object (K,)
        (force touch; empty else).
      finger_sensors: sensordata addresses of the phalanges' normal forces (K, F) (force
        touch; empty else).
      zone_pos_sensors, zone_quat_sensors: sensordata addresses of each zone's position
        (3 values) and quaternion (4) in each object's body frame (K, 1 + F) (proximity
        touch; empty else).
    """

    mount_qpos: np.ndarray
    object_qpos: int
    object_qvel: int
    objects_qpos: np.ndarray
    objects_qvel: np.ndarray
    mount_ctrl: np.ndarray
    flex_ctrl: np.ndarray
    flex_qpos: np.ndarray
    flex_open: np.ndarray
    flex_closed: np.ndarray
    zone_geoms: np.ndarray
    object_geoms: np.ndarray
    palm_sensor: np.ndarray
    finger_sensors: np.ndarray
    zone_pos_sensors: np.ndarray
    zone_quat_sensors: np.ndarray

    @property
    def n_objects(self) -> int:
        """K, the world's objects."""
        return len(self.objects_qpos)

    @classmethod
    def of(cls, model: mujoco.MjModel, cfg: WorldConfig) -> WorldIndex:
        h = cfg.hand
        mount_qpos = np.array([model.joint(f"mount_{a}").qposadr[0] for a in "xyz"])
        mount_ctrl = np.array([model.actuator(f"mount_{a}").id for a in "xyz"])
        flex, open_, closed = [], [], []
        for i in range(len(h.finger_offsets)):
            for j in range(len(h.finger_lengths)):
                flex.append(model.actuator(f"finger{i}_{j + 1}").id)
                open_.append(0.0)
                closed.append(h.finger_closed[j])
        for j in range(len(h.thumb_lengths)):
            flex.append(model.actuator(f"thumb_{j + 1}").id)
            open_.append(h.thumb_open[j])
            closed.append(h.thumb_closed[j])
        zones = ["palm", *(model.actuator(a).name for a in flex)]
        force = cfg.touch == "force"
        k_objects = 0
        while mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, object_name(k_objects)) >= 0:
            k_objects += 1
        tags = ["" if k == 0 else str(k) for k in range(k_objects)]

        def adr(name: str) -> int:
            return int(model.sensor(name).adr[0])

        def table(fmt: str, names) -> np.ndarray:
            return np.array([[adr(fmt.format(t, z)) for z in names] for t in tags], int)

        none = np.zeros((k_objects, 0), int)
        joints = [model.joint(object_name(k)) for k in range(k_objects)]
        return cls(
            mount_qpos=mount_qpos,
            object_qpos=int(joints[0].qposadr[0]),
            object_qvel=int(joints[0].dofadr[0]),
            objects_qpos=np.array([int(j.qposadr[0]) for j in joints]),
            objects_qvel=np.array([int(j.dofadr[0]) for j in joints]),
            mount_ctrl=mount_ctrl,
            flex_ctrl=np.array(flex),
            flex_qpos=model.jnt_qposadr[model.actuator_trnid[np.array(flex), 0]],
            flex_open=np.array(open_),
            flex_closed=np.array(closed),
            zone_geoms=np.array([model.geom(z).id for z in zones]),
            object_geoms=np.array([model.geom(object_name(k)).id for k in range(k_objects)]),
            palm_sensor=table("touch{}_{}", ["palm"])[:, 0] if force else np.zeros(0, int),
            finger_sensors=table("touch{}_{}", zones[1:]) if force else none,
            zone_pos_sensors=none if force else table("near{}_{}_pos", zones),
            zone_quat_sensors=none if force else table("near{}_{}_quat", zones),
        )
