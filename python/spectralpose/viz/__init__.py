"""Pictures and pages: shaded renders of per-vertex signals (:mod:`.render`), skeleton drawings
(:mod:`.draw`) and the HTML report (:mod:`.report`). matplotlib is imported lazily."""

from .draw import draw_skeleton
from .render import (
    part_colors,
    render_analysis,
    render_parts,
    render_scalar,
    save_colored_ply,
    vertex_colors,
)

__all__ = [
    "draw_skeleton",
    "part_colors",
    "render_analysis",
    "render_parts",
    "render_scalar",
    "save_colored_ply",
    "vertex_colors",
]
