# Stage 2: the LIGGGHTS run of a case, under MPI.
#
# MPI is a resource and the launcher a profile setting: the rule asks for `tasks` ranks
# and runs `granmix run DIR --ranks {tasks} --mpi {mpi}`, which starts
# `{mpi} -n {tasks} liggghts ...` in the case directory. The grid file sets `ranks` and
# `mpi` (default mpiexec); the SLURM profile replaces `mpi` with srun. Locally the rule
# takes one core per rank (threads = tasks), so snakemake --cores N never runs more ranks
# than cores.
#
# On a cluster (SLURM) the simulation is the only job that needs a node of its own: it is
# in the job group `case` with the analysis that follows it (analyse.smk), so that the
# two go into one submission and the deposit is measured in the allocation the run has
# just finished in. A group job asks for the larger memory and CPU count of the two and
# the sum of their run times. Every other rule is a local rule: seconds of work that run
# on the login node instead of queueing for one (docs/cluster.md). Locally groups change
# nothing.
#
# Resume: the only output is run.json, which granmix run writes last, atomically, when
# the run has finished. The case directory with its restart files is not an output, so
# Snakemake never deletes it: a job killed mid-run (Ctrl-C, a node failure, a SLURM time
# limit) leaves run.json missing, and the next run of the job (`snakemake` again, or the
# SLURM profile's retry) continues from the newest complete restart file.
#
# Run time and memory for schedulers come from the case size
# (granmix.scenes.cost.estimate_cost):
#   particles = packing_fraction * q * gap * duration * (c_l / v_l + (1 - c_l) / v_s)
#               (fed solid volume over particle volume, v = pi d^3 / 6)
#   steps     = duration / dt,  dt = t_c / steps_per_collision
#   work      = particles * steps / 2 particle-steps (the heap fills linearly)
#   runtime   = attempt * (2 * work / (5e6 * (1 + 0.8 (ranks - 1))) / 60 + 5) minutes
#               (5e6 particle-steps/s/core measured; 0.8 parallel efficiency per extra
#               rank; a factor 2 of margin; 5 minutes of start-up; a resubmitted job,
#               attempt 2, gets twice the time and resumes)
#   mem_mb    = 300 * ranks + 2e-3 * particles


from granmix.scenes.cost import estimate_cost


rule simulate:
    input:
        "results/{grid}/cases/{id}/case.json",
    output:
        "results/{grid}/cases/{id}/run.json",
    log:
        "results/{grid}/logs/simulate/{id}.log",
    group:
        "case"
    conda:
        "../envs/granmix.yaml"
    threads: GRID.ranks
    resources:
        tasks=GRID.ranks,
        mpi=GRID.mpi,
        runtime=lambda wildcards, attempt: estimate_cost(
            GRID.case(wildcards.id).scene, GRID.ranks, attempt, scene_type=GRID.scene_type
        ).runtime_min,
        mem_mb=lambda wildcards: estimate_cost(
            GRID.case(wildcards.id).scene, GRID.ranks, scene_type=GRID.scene_type
        ).mem_mb,
    params:
        dir=lambda wildcards, output: os.path.dirname(output[0]),
    shell:
        'granmix run {params.dir} --ranks {resources.tasks} --mpi "{resources.mpi}" --no-progress > {log} 2>&1'
