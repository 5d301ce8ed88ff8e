# Kanamiya 2018's controller by name (`max-push --variant NAME`, `compare --preset NAME`);
# read as data by balancectl/experiments/presets.py.
ramv:
  description: velocity-resolved RAM/V (eq. 15) with the reaction-null-space RAV input (eq. 20)
  overrides: ["controller={type: ramv, rav: reaction_null_space}"]
