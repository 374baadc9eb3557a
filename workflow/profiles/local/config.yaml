# Snakemake profile for one machine:  snakemake --profile workflow/profiles/local ...
# Every entry is a long command-line option without its dashes; an option given on the
# command line wins over the same entry here.
#
# The workflow's default profile (profiles/default/config.yaml) is read as well and wins
# key by key: the cores (all of the machine's; pass --cores N for fewer) come from there.
# keep-going, rerun-incomplete and show-failed-logs are repeated below so that this
# profile says everything a local run uses, also with --workflow-profile none.

# MPI ranks take cores too: the simulation rule asks for as many threads as it has
# ranks (`tasks`), so the local scheduler never runs more ranks than there are cores.
# The launcher is the grid file's `mpi` (default `mpiexec`, found on PATH); nothing is
# overridden here.
#
# Running as root (containers, CI): Open MPI's mpiexec refuses to start as root
# unless both OMPI_ALLOW_RUN_AS_ROOT=1 and OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 are set.
# That is a property of the machine, not of the workflow, so it is not set here:
# `granmix run` sets both for its launcher when it runs as root, and anything else
# launched by hand as root needs them in the environment.

# A case that fails (a diverging simulation, say) should not stop the other cases of
# a grid; the summary waits for all of them and so is not made until it is fixed.
keep-going: true

# A run killed mid-way leaves its outputs marked incomplete; rerun those jobs instead
# of stopping to ask.
rerun-incomplete: true

# Show each shell command as it runs, so a failing LIGGGHTS call can be repeated
# by hand from the log.
printshellcmds: true

# Print the log of a failed job (every rule has one) at the end of the run.
show-failed-logs: true

# Local file systems show outputs at once; only a short grace period is needed.
latency-wait: 5
