"""The world layer: objects, the MJCF scene (table, hand on a Cartesian mount, forearm,
tactile zones, one object or a scene of up to four), placing a scene's objects, the swipe,
the Stage I sampler and the MJX model table."""

from devjax.world.mjx_models import ModelGroup, ModelTable, gather_model, padded_size
from devjax.world.objects import (
    LIBRARY,
    STAGE2_OBJECTS,
    ObjectSpec,
    get_object,
    random_objects,
)
from devjax.world.placement import check_overlaps, overlaps, scene_qpos
from devjax.world.sampler import Stage1Sampler, sample_stage1
from devjax.world.scene import (
    MAX_OBJECTS,
    HandConfig,
    Scene,
    WorldConfig,
    WorldIndex,
    build_model,
    scene_objects,
    world_xml,
)
from devjax.world.swipe import (
    SwipeParams,
    as_swipe_params,
    check_swipe_params,
    mirror_x,
    stack_params,
    swipe_point,
    take_params,
)

__all__ = [
    "LIBRARY",
    "MAX_OBJECTS",
    "STAGE2_OBJECTS",
    "Scene",
    "HandConfig",
    "ModelGroup",
    "ModelTable",
    "ObjectSpec",
    "Stage1Sampler",
    "SwipeParams",
    "WorldConfig",
    "WorldIndex",
    "as_swipe_params",
    "build_model",
    "check_overlaps",
    "check_swipe_params",
    "gather_model",
    "get_object",
    "mirror_x",
    "overlaps",
    "padded_size",
    "random_objects",
    "sample_stage1",
    "scene_objects",
    "scene_qpos",
    "stack_params",
    "swipe_point",
    "take_params",
    "world_xml",
]
