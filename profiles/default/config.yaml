# The workflow's default profile. Snakemake reads it by itself (as a "workflow profile",
# profiles/default/ next to the Snakefile), so a bare `snakemake` and `make demo` use it;
# `--workflow-profile none` leaves it out. Every entry is a long command-line option
# without its dashes; an option given on the command line wins over the same entry here.
#
# It is read together with any --profile (workflow/profiles/local, workflow/profiles/slurm)
# and wins over that profile key by key, so it holds only what is right on one machine
# and on a cluster alike. Machine- and site-specific settings (latency-wait, jobs,
# resources, the MPI launcher) stay in those profiles.

# A bare `snakemake` must be told how many cores it may use; all of them. MPI ranks count
# against them (the simulation rule takes one thread per rank), so no more ranks run than
# there are cores. Pass --cores N to use fewer. Under the SLURM executor this is only the
# most threads a job may ask for: a job's CPUs come from its `tasks` and `cpus_per_task`
# (workflow/profiles/slurm).
cores: all

# A case that fails (a diverging simulation, say) should not stop the other cases of a
# grid: they run to the end, and the table and figures that need the failed case wait
# until it is fixed.
keep-going: true

# A job killed mid-way (Ctrl-C, a lost node, a wall-time limit) leaves its outputs marked
# incomplete; rerun those jobs instead of stopping to ask. A killed simulation resumes
# from its newest restart file (docs/workflow.md, Interruption and resume).
rerun-incomplete: true

# Every rule writes a log under results/<grid>/logs/; print the log of a failed job at
# the end of the run, so the reason is on screen without looking for the file.
show-failed-logs: true
