"""Clustering stage (thesis section 5.2): per-triangle cluster IDs from information-theoretic channels.

``cluster_scene`` runs Algorithm 3 over a ``Scene``: each channel refines the
clusters the previous one produced; animated scenes are refined keyframe by
keyframe. ``stage.cluster_asset`` does it for an asset folder and writes ``clusters.usda``.
"""

from suture.pipeline.cluster.channels import (
    CHANNELS,
    Channel,
    ChannelData,
    MaterialChannel,
    OrientationChannel,
    StretchChannel,
    VisibilityChannel,
)
from suture.pipeline.cluster.clustering import Tuning, cluster_channel, cluster_scene
from suture.pipeline.cluster.preview import palette, render_clusters
from suture.pipeline.cluster.scene import Scene

__all__ = [
    "CHANNELS",
    "Channel",
    "ChannelData",
    "MaterialChannel",
    "OrientationChannel",
    "Scene",
    "StretchChannel",
    "Tuning",
    "VisibilityChannel",
    "cluster_channel",
    "cluster_scene",
    "palette",
    "render_clusters",
]
