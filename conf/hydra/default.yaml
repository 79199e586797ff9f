# Outputs live under paths.output_root; a run never changes or depends on the current directory.
run:
  dir: ${paths.output_root}/${task_name}/runs/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.output_root}/${task_name}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
help:
  app_name: EneAD
  # enead.help_page: the experiments, or for +experiment=NAME its groups and every settings key
  # with its value, unit, range and help text, from the schemas (Hydra's default: the whole config)
  template: ${enead_help:}
