# Nava et al. 2016's controller variants by name (`max-push --variant NAME`,
# `compare --preset NAME`); read as data by balancectl/experiments/presets.py.
classical:
  description: the classical momentum-based torque controller (eqs. 12, 15)
  overrides: ["controller.variant=classical"]
corrected:
  description: the integral-corrected momentum controller (Lemma 2, eqs. 22-23)
  overrides: ["controller.variant=corrected"]
