# @package _global_
# Shared by every recipe in conf/experiment/ (listed in their defaults; not a recipe itself).
agent:
  preact_l2: 0.001        # the recipes' pre-activation penalty unless they set theirs (their shipped policies were
                          # trained with it; the default run uses 0)
train:
  eval:
    every_frames: 25000   # best.pt = best success, ties broken by mean arrival time
    target_actor: false   # the recipes evaluate the online actor only unless they set true
hydra:
  run:                    # outputs/experiment/<recipe>/<time>
    dir: outputs/experiment/${hydra:runtime.choices.experiment}/${now:%Y-%m-%d_%H-%M-%S}
