# nbvtai's defaults, which are the paper's (GenNBV supplement and released code): the 400 x 400 camera with
# 0.1 m coverage voxels, the 20 x 20 x 20 grid, 100-step episodes from a first view looking straight down.
# The file names no key: every default is written once, with its unit, in nbvtai/config.py (EnvConfig);
# pass this file where a config is asked for and the defaults are meant.
