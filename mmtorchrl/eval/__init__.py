"""Evaluation: the paper's protocols for any controllers, their statistics, tables and figures."""
from mmtorchrl._lazy import lazy_exports

_EXPORTS = {"draw_world": "mmtorchrl.eval.render", "render_trajectories": "mmtorchrl.eval.render",
            "evaluate": "mmtorchrl.eval.runner"}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
