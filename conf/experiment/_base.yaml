# @package _global_
# Shared by every recipe in conf/experiment/ (listed in their defaults; not a recipe itself).
train:
  eval:
    every_frames: 25000   # best.pt = best success, ties broken by mean arrival time
hydra:
  run:                    # outputs/experiment/<recipe>/<time>
    dir: outputs/experiment/${hydra:runtime.choices.experiment}/${now:%Y-%m-%d_%H-%M-%S}
