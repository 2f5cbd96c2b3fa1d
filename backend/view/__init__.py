"""The live 3D view of the ring (viser): geometry in pure numpy, the scene, the render thread."""

from backend.view.ring_view import RingView

__all__ = ["RingView"]
