"""Persistence and codecs: the only place image bytes are decoded or encoded."""
