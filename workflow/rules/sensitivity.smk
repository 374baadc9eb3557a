# The sensitivity screen (docs/fidelity.md): chute runs of a two-level design -> one
# response per run -> main effects with errors and the report.
#
#   snakemake sensitivity --configfile workflow/config/sensitivity.yaml --cores 2
#
# The screen file (workflow/schemas/sensitivity.schema.yaml) is checked by
# granmix.studies.sensitivity.design.load_screen, the same check as `granmix sensitivity plan`.
# Outputs go to results/sensitivity/<name>/: runs/<case id>/ (one chute run directory per
# case, resumable like every run) and report/ (chute.csv, effects.csv, report.md).
#
# On a cluster each run is a submission; the report reads the dumps of every run and is
# one more.

from granmix.scenes.cost import estimate_cost
from granmix.studies.sensitivity.design import cases as screen_cases, load_screen

SCREEN = warned_once(load_screen, config)
SCREEN_CONFIG = workflow.configfiles[-1] if workflow.configfiles else ""
SCREEN_CASES = {c.id: c for c in screen_cases(SCREEN)}
SCREEN_DIR = f"results/sensitivity/{SCREEN['name']}"


rule sensitivity_simulate:
    output:
        f"{SCREEN_DIR}/runs/{{id}}/run.json",
    log:
        f"{SCREEN_DIR}/logs/simulate/{{id}}.log",
    conda:
        "../envs/granmix.yaml"
    threads: SCREEN["ranks"]
    resources:
        tasks=SCREEN["ranks"],
        mpi=SCREEN["mpi"],
        runtime=lambda wildcards, attempt: estimate_cost(
            SCREEN_CASES[wildcards.id].scene, SCREEN["ranks"], attempt, scene_type="chute"
        ).runtime_min,
    params:
        config=SCREEN_CONFIG,
        runs=lambda wildcards, output: os.path.dirname(os.path.dirname(output[0])),
    shell:
        'granmix sensitivity run {params.config} -w {params.runs} --case {wildcards.id} --mpi "{resources.mpi}" > {log} 2>&1'


rule sensitivity_report:
    input:
        expand(f"{SCREEN_DIR}/runs/{{id}}/run.json", id=sorted(SCREEN_CASES)),
    output:
        table=f"{SCREEN_DIR}/report/chute.csv",
        effects=f"{SCREEN_DIR}/report/effects.csv",
        md=f"{SCREEN_DIR}/report/report.md",
    log:
        f"{SCREEN_DIR}/logs/report.log",
    conda:
        "../envs/granmix.yaml"
    params:
        config=SCREEN_CONFIG,
        runs=f"{SCREEN_DIR}/runs",
        dir=lambda wildcards, output: os.path.dirname(output.md),
    shell:
        "granmix sensitivity report {params.config} -w {params.runs} -o {params.dir} > {log} 2>&1"


rule sensitivity:
    default_target: True
    input:
        rules.sensitivity_report.output.md,
