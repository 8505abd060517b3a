"""Classical and optimal controllers, called like a loaded policy (`policy(td) -> td["action"]`):
steering rules, the geodesic planner, the timed controller and the free-space and channel dynamic
programs. Training (demonstrations) and evaluation (baselines) both use them."""
from mmtorchrl._lazy import lazy_exports

_EXPORTS = {"BaselineParams": "mmtorchrl.controllers.params", "BaselinePolicy": "mmtorchrl.controllers.baselines",
            "make_baseline": "mmtorchrl.controllers.baselines", "parse_baseline": "mmtorchrl.names",
            "GeodesicPlanner": "mmtorchrl.controllers.planner", "DPSettings": "mmtorchrl.controllers.dp",
            "DPPolicy": "mmtorchrl.controllers.dp", "ChannelDPSettings": "mmtorchrl.controllers.dp_channel"}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = list(_EXPORTS)
