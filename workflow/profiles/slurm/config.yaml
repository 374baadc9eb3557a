# Snakemake profile for a SLURM cluster:  snakemake --profile workflow/profiles/slurm ...
# Needs snakemake-executor-plugin-slurm (installed with granmix[workflow]). Run it on a
# login node, inside tmux or screen: this process submits the jobs and follows them
# to the end. Every entry is a long command-line option without its dashes; an option
# given on the command line wins over the same entry here. docs/cluster.md covers the
# install, the site's settings and resuming a grid.
#
# The workflow's default profile (profiles/default/config.yaml) is read as well and wins
# key by key; it holds only what suits a cluster too. keep-going, rerun-incomplete and
# show-failed-logs are repeated below so that this profile is complete on its own.
#
# Which jobs are submitted: one per simulation. The simulation and the analysis of its
# deposit are one job group (`case`) and go into one submission; every other rule
# (rendering a case, the table, the figures) is a local rule that runs here, on the
# login node, in seconds. The paper grid submits 62 jobs.

# Each job becomes one `sbatch` submission; inside it, the rule runs through the
# plugin's job-step executor.
executor: slurm

# At most this many jobs queued or running at once. A grid has one submission per
# case; 100 keeps a paper grid (62 cases) in the queue at once without flooding it.
jobs: 100

# The local rules run on the login node, which is shared: at most two at once.
local-cores: 2

# Resources every job gets unless its rule says otherwise. Fill in the two
# placeholders for your site (`sinfo -s` lists partitions, `sacctmgr show assoc user=$USER`
# your accounts). Left out, the plugin uses the cluster's default partition and an
# account guessed from your recent jobs, or none, as a site without accounting expects.
default-resources:
  # slurm_partition: "compute"
  # slurm_account: "my_project"
  #
  # Wall time in minutes for jobs whose rule gives none (the analysis: seconds to a few
  # minutes). The simulation rule sets its own runtime from the case size
  # (workflow/rules/simulate.smk); a submission of the group `case` asks for the
  # simulation's runtime plus this.
  runtime: 30
  # Memory in MB per job. Analysis reads one case's dumps at a time; 2 GB leaves room
  # for the largest (paper) dumps. The simulation rule sets its own from the particle
  # count; a group asks for the larger of the two.
  mem_mb: 2000

# The simulation rule starts `{resources.mpi} -n {resources.tasks} liggghts ...` (through
# `granmix run`); the value here replaces the grid file's `mpi` on the cluster.
# A --set-resources on the command line replaces this whole section: repeat both
# entries there.
set-resources:
  simulate: &mpi_job
    # On SLURM the ranks are started by `srun` inside the job's allocation
    # (--ntasks = tasks), not by mpiexec. `--mpi=pmix` is needed because Debian's (and
    # most distributions') Open MPI 4 is built against PMIx and not against Slurm's
    # PMI2: with plain `srun` (MpiDefault=none) every rank fails in MPI_Init
    # ("OPAL ERROR: Unreachable"). Slurm's pmix plugin loads libpmix.so at run time; on
    # Debian that file comes with libpmix-dev, without which srun reports
    # "can not load PMIx library". If your site sets MpiDefault=pmix you may write
    # just "srun"; `srun --mpi=list` shows what the site offers. "mpirun" is no
    # substitute here: the plugin's job step clears SLURM_NODELIST and
    # SLURM_TASKS_PER_NODE (it keeps SLURM_JOB_ID) before running the rule, and Open
    # MPI's mpirun then stops with "unable to find ... SLURM_NODELIST".
    mpi: "srun --mpi=pmix"
    # Locally the rule asks for one thread per rank so ranks count against the
    # cores; on SLURM the plugin would turn that into --cpus-per-task = threads,
    # i.e. tasks x tasks CPUs (on a 2-CPU node a 2-rank job would wait forever for a
    # second node). One CPU per task (rank) is what LIGGGHTS uses.
    cpus_per_task: 1
  # The accuracy study's and the calibration's runs (workflow/rules/accuracy.smk,
  # calibrate.smk) launch the same way.
  accuracy_simulate: *mpi_job
  calibrate_simulate: *mpi_job

# The plugin follows its jobs with `sacct`, which needs the cluster's accounting
# database (slurmdbd). On a cluster without one, sacct answers "Slurm accounting
# storage is disabled"; follow the jobs with squeue instead (it needs MinJobAge of at
# least 120 s, see `scontrol show config`):
# slurm-status-command: squeue

# Give a failed job one more chance: a node failure or a simulation that hit its time
# limit is resubmitted, and a long LIGGGHTS run resumes from its restart file.
retries: 1

# On a shared file system an output may appear on the login node some seconds after
# the job that wrote it has ended; wait up to a minute before calling it missing.
latency-wait: 60

# A case that fails should not stop the other cases of a grid.
keep-going: true

# Jobs killed by the scheduler leave incomplete outputs; rerun them on the next
# invocation instead of stopping to ask.
rerun-incomplete: true

# Show each shell command, and the log of any failed job at the end of the run.
printshellcmds: true
show-failed-logs: true

