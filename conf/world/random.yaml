# A generated map (mmtorchrl/physics/generators.py): seeded, with a free path across it.
#   python train.py world=random world.family=maze world.corridor=6 world.seed=3
#   python train.py world=random world.maps=8     # eight maps, each motor in its own: many worlds per batch
name: random
periodic: false
family: obstacles   # obstacles (discs and rectangles) | porous (overlapping disc grains) | maze | channel (with obstacles)
                    # | mixed (world.maps >= 4: map k of the k mod 4-th family of this list)
height: 60          # pixels (1 px = 1a) across, along x
width: 90           # pixels along y; the free path runs from the side y = 0 to y = width - 1
porosity: 0.8       # free fraction of the area (of the channel's, for channel), in (0, 1)
size_min: 1.5       # smallest obstacle half-size / grain radius, a
size_max: 4.0       # largest, a
corridor: 6.0       # maze: corridor width, a (>= 4: a motor is 2a wide)
channel_width: 20.0 # channel: width across the channel, a
seed: 0             # the map (same seed, same map on every machine)
maps: 1             # K maps of seeds seed .. seed + K - 1 in one batch, motor i in map i % K (1: one map for all)
