# A user map: world=map world.name=path/to/map.png (or .npy); nonzero pixels are obstacles,
# pixel size 1a, map[i, j] centred at (x, y) = (i, j); outside the map counts as obstacle.
name: ???
periodic: false   # true: the map repeats along y (its second axis)
