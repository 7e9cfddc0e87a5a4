"""The pinned stack imports together, MJX included."""

from importlib import metadata


def test_mjx_imports_and_matches_mujoco():
    import mujoco
    from mujoco import mjx

    assert hasattr(mjx, "put_model")
    assert metadata.version("mujoco") == metadata.version("mujoco-mjx") == mujoco.__version__


def test_public_packages_import():
    import devjax  # noqa: F401
    import kernels

    assert callable(kernels.minjerk)
