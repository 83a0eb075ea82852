"""``annotate inspect``: what is in a bag (topics, types, counts, rates, resolutions, guessed roles)."""

from __future__ import annotations

import pathlib

from softdrone_core import bag_read as br


def inspect_bag(path: str | pathlib.Path) -> dict:
    """Topics of one bag (:class:`softdrone_core.bag_read.TopicInfo` as dicts) and the guessed colour/depth/info topics."""
    p = pathlib.Path(path)
    topics = br.list_topics(p)
    g = br.guess_topics(topics)
    return {"bag": str(p), "topics": [t.to_dict() for t in topics],
            "guess": {"color": g.color, "depth": g.depth, "camera_info": g.camera_info}}
