"""3D replay of stored candidates in the browser, with viser (issue 3, item 4).

A scene asset is built once per task from its MuJoCo model's geoms (or, for 1-D tasks, its
landscape); each browser client gets its own copies of it, posed from ``mj_forward`` on the
candidate's qpos, and its own playback controls. See :class:`ReplayServer`.
"""

from server.replay.assets import AssetCache, load_asset
from server.replay.curve import CurveAsset
from server.replay.playback import Playback, ReplayItem
from server.replay.scene import MujocoAsset
from server.replay.server import CANDIDATES_PATH, ReplayServer
from server.replay.session import ReplaySession

__all__ = [
    "CANDIDATES_PATH",
    "AssetCache",
    "CurveAsset",
    "MujocoAsset",
    "Playback",
    "ReplayItem",
    "ReplayServer",
    "ReplaySession",
    "load_asset",
]
