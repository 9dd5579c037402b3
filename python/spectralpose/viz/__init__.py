"""Pictures and pages: shaded renders of per-vertex signals (:mod:`.render`), skeleton drawings
(:mod:`.draw`), the HTML report (:mod:`.report`) and which way is up in the pictures
(:mod:`.orientation`). matplotlib is imported lazily."""

from .draw import draw_skeleton
from .orientation import UpDecision, detect_up, detect_ups
from .render import (
    part_colors,
    render_analysis,
    render_parts,
    render_scalar,
    save_colored_ply,
    vertex_colors,
)

__all__ = [
    "UpDecision",
    "detect_up",
    "detect_ups",
    "draw_skeleton",
    "part_colors",
    "render_analysis",
    "render_parts",
    "render_scalar",
    "save_colored_ply",
    "vertex_colors",
]
