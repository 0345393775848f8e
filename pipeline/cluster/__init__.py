"""Clustering stage (thesis section 5.2): per-triangle cluster IDs from information-theoretic channels.

``cluster_scene`` runs Algorithm 3 over a ``Scene``: each channel refines the
clusters the previous one produced; animated scenes are refined keyframe by
keyframe. ``cluster_asset`` does it for an asset folder and writes ``clusters.usda``.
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
from suture.pipeline.cluster.clustering import ClusterOptions, cluster_channel, cluster_scene
from suture.pipeline.cluster.scene import Scene

__all__ = [
    "CHANNELS",
    "Channel",
    "ChannelData",
    "ClusterOptions",
    "MaterialChannel",
    "OrientationChannel",
    "Scene",
    "StretchChannel",
    "VisibilityChannel",
    "cluster_channel",
    "cluster_scene",
]
