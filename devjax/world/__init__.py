"""The world layer: objects, the MJCF scene (table, hand on a Cartesian mount, forearm,
tactile zones, one object), the swipe, the Stage I sampler and the MJX model table."""

from devjax.world.mjx_models import ModelGroup, ModelTable, gather_model, padded_size
from devjax.world.objects import (
    LIBRARY,
    STAGE2_OBJECTS,
    ObjectSpec,
    get_object,
    random_objects,
)
from devjax.world.sampler import Stage1Sampler, sample_stage1
from devjax.world.scene import HandConfig, WorldConfig, WorldIndex, build_model, world_xml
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
    "STAGE2_OBJECTS",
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
    "check_swipe_params",
    "gather_model",
    "get_object",
    "mirror_x",
    "padded_size",
    "random_objects",
    "sample_stage1",
    "stack_params",
    "swipe_point",
    "take_params",
    "world_xml",
]
