# The cost-accuracy study (docs/accuracy.md): error of xbar_l - 0.5 against run time
# along three axes (simulated duration, time step N, heap size).
#
#   snakemake accuracy --configfile workflow/config/accuracy.yaml --cores 2
#   snakemake accuracy --configfile workflow/config/accuracy-cluster.yaml --profile workflow/profiles/slurm
#
# The config is a study (workflow/schemas/accuracy.schema.yaml), not a grid; this file
# reads it only when it has a `study` key. granmix.studies.accuracy.study.load_study checks it and
# resolves every run before any job starts. Each run is one job (render if needed, run
# LIGGGHTS, record the CPU time), then one measurement job (the whole run and, for a
# point's reference run, the deposit up to each end time), then one report job that
# writes the table, a figure per axis and the chosen defaults and prints the table.
# On a cluster a run and its measurement are one submission (job group `run`) and the
# report is a local rule (seconds, on the login node): one submitted job per run.
#
# Like the grid's simulate rule, the only outputs of a run are run.json and cost.json,
# written when the run has finished; the run directory with its restart files is not
# an output, so a killed job resumes from its newest restart file.

from granmix.studies.accuracy.study import load_study
from granmix.scenes.cost import estimate_cost

if "study" in config:
    ACCURACY = warned_once(load_study, config, label=", ".join(map(str, workflow.configfiles)) or "--config")
    _ACC_ROOT = f"results/{ACCURACY.name}"
    _ACC_STUDY = workflow.configfiles[-1] if workflow.configfiles else None

    rule accuracy:
        input:
            f"{_ACC_ROOT}/defaults.json",

    rule accuracy_simulate:
        output:
            run=f"{_ACC_ROOT}/runs/{{run}}/run.json",
            cost=f"{_ACC_ROOT}/runs/{{run}}/cost.json",
        log:
            f"{_ACC_ROOT}/logs/simulate/{{run}}.log",
        group:
            "run"
        conda:
            "../envs/granmix.yaml"
        threads: lambda wildcards: ACCURACY.run_ranks(wildcards.run)
        resources:
            tasks=lambda wildcards: ACCURACY.run_ranks(wildcards.run),
            mpi=ACCURACY.mpi,
            runtime=lambda wildcards, attempt: estimate_cost(
                ACCURACY.run(wildcards.run).scene, ACCURACY.run_ranks(wildcards.run), attempt
            ).runtime_min,
            mem_mb=lambda wildcards: estimate_cost(
                ACCURACY.run(wildcards.run).scene, ACCURACY.run_ranks(wildcards.run)
            ).mem_mb,
        params:
            study=_ACC_STUDY,
        shell:
            'granmix accuracy simulate {params.study} {wildcards.run} --ranks {resources.tasks} --mpi "{resources.mpi}" > {log} 2>&1'

    rule accuracy_measure:
        input:
            f"{_ACC_ROOT}/runs/{{run}}/run.json",
            f"{_ACC_ROOT}/runs/{{run}}/cost.json",
        output:
            f"{_ACC_ROOT}/runs/{{run}}/accuracy.json",
        log:
            f"{_ACC_ROOT}/logs/measure/{{run}}.log",
        group:
            "run"
        conda:
            "../envs/granmix.yaml"
        params:
            study=_ACC_STUDY,
            # What the measurement records depends on the axes the run is on (a reference
            # run put on the time-step axis also needs its deposit up to timestep.end_time):
            # a changed study re-measures the runs whose records changed (params trigger).
            records=lambda wildcards: (
                ",".join(ACCURACY.run(wildcards.run).axes),
                ACCURACY.end_times if "duration" in ACCURACY.run(wildcards.run).axes else (),
                ACCURACY.timestep_end_time if "timestep" in ACCURACY.run(wildcards.run).axes else None,
            ),
        shell:
            "granmix accuracy measure {params.study} {wildcards.run} > {log} 2>&1"

    rule accuracy_report:
        input:
            ACCURACY.run_files("accuracy.json"),
        output:
            defaults=f"{_ACC_ROOT}/defaults.json",
            table=f"{_ACC_ROOT}/accuracy.csv",
        log:
            f"{_ACC_ROOT}/logs/report.log",
        localrule: True
        conda:
            "../envs/granmix.yaml"
        params:
            study=_ACC_STUDY,
        shell:
            # tee: the target prints the table and the chosen defaults it wrote.
            "set -o pipefail; granmix accuracy report {params.study} 2>&1 | tee {log}"

else:

    rule accuracy:
        run:
            raise ValueError(
                "the accuracy target needs a study config: "
                "snakemake accuracy --configfile workflow/config/accuracy.yaml --cores 2"
            )
