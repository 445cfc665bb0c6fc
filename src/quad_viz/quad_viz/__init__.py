"""Watching a flight in Foxglove: the 3D scene (pure: scene.py; node: scene_node.py), the live WebSocket
bridge on foxglove-sdk (bridge.py) and the shipped layout (layout.py, layouts/quad.json)."""
