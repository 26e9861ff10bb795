"""Headless OpenGL choice for MuJoCo, made before ``mujoco`` is first imported.

MuJoCo's Python bindings read ``MUJOCO_GL`` once, when ``mujoco`` is imported, and PyOpenGL
reads ``PYOPENGL_PLATFORM`` once, when ``OpenGL`` is imported. So every process that renders
(the worker, each clip-rendering subprocess) calls :func:`configure_gl` before anything
imports ``mujoco``; ``trainer.render`` does so at its own import.

What was measured on a CPU-only Debian 12 machine (Mesa 22.3, llvmpipe; see
``benchmarks/RESULTS.md``, "## Clips"): both ``osmesa`` (needs the Debian package
``libosmesa6``) and ``egl`` (``libegl1`` + ``libegl-mesa0``, surfaceless llvmpipe) work and
render at about the same speed, since both end in the same llvmpipe rasterizer. ``osmesa``
is the default on a CPU machine as it needs no display, device node or EGL vendor setup; if
libOSMesa is missing but libEGL is present, ``egl`` is used instead.
"""

from __future__ import annotations

import ctypes.util
import glob
import logging
import os
import sys

logger = logging.getLogger(__name__)

_HEADLESS = ("egl", "osmesa")


def _has_gpu() -> bool:
    """Whether a GPU device node is visible (NVIDIA, or a DRM render node)."""
    return bool(glob.glob("/dev/nvidia[0-9]*") or glob.glob("/dev/dri/renderD*"))


def _has_library(name: str) -> bool:
    return ctypes.util.find_library(name) is not None


def _auto_choice() -> str:
    if _has_gpu() and _has_library("EGL"):
        return "egl"
    if _has_library("OSMesa"):
        return "osmesa"
    if _has_library("EGL"):
        logger.warning("libOSMesa not found (apt-get install libosmesa6); using MUJOCO_GL=egl")
        return "egl"
    logger.warning("neither libOSMesa nor libEGL found; MUJOCO_GL=osmesa will fail to render")
    return "osmesa"


def configure_gl() -> str:
    """Choose the headless GL backend for MuJoCo and export it to the environment.

    A ``MUJOCO_GL`` already set by the user wins (``egl``, ``osmesa``, or anything else MuJoCo
    accepts). Otherwise ``egl`` on a machine with a GPU and ``osmesa`` on a CPU machine.
    ``PYOPENGL_PLATFORM`` is set to match when the choice is ``egl`` or ``osmesa`` and the
    user has not set it. Safe to call more than once.

    Returns:
        The value of ``MUJOCO_GL`` now in effect, lower case.
    """
    user_choice = os.environ.get("MUJOCO_GL", "").strip().lower()
    choice = user_choice or _auto_choice()
    if "mujoco" in sys.modules and not user_choice:
        # mujoco already picked its context class from an unset MUJOCO_GL (GLFW): too late.
        logger.warning(
            "mujoco was imported before configure_gl(); MUJOCO_GL=%s will not take effect "
            "in this process",
            choice,
        )
    os.environ["MUJOCO_GL"] = choice
    if choice in _HEADLESS:
        os.environ.setdefault("PYOPENGL_PLATFORM", choice)
    return choice
