# Stage 3: measure each deposit (granmix analyse: xbar_l with its uncertainty, the
# 20-bin profile), then join the cases into the grid table results/<grid>/summary.csv.
#
# On a cluster the analysis of a case runs in the same submission as its simulation
# (group `case`, simulate.smk): it reads that run's dumps, up to some GB for a paper
# heap, and would otherwise wait in the queue again. The table is a local rule (a
# second of reading metrics.json files).


rule analyse:
    input:
        "results/{grid}/cases/{id}/run.json",
    output:
        metrics="results/{grid}/cases/{id}/metrics.json",
        profile="results/{grid}/cases/{id}/profile.csv",
    log:
        "results/{grid}/logs/analyse/{id}.log",
    group:
        "case"
    conda:
        "../envs/granmix.yaml"
    params:
        dir=lambda wildcards, output: os.path.dirname(output.metrics),
    shell:
        "granmix analyse {params.dir} --serial > {log} 2>&1"


rule summary:
    input:
        cases=GRID.case_files(list(GRID.cases), "case.json"),
        metrics=GRID.case_files(list(GRID.cases), "metrics.json"),
    output:
        "results/{grid}/summary.csv",
    log:
        "results/{grid}/logs/summary.log",
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        dirs=GRID.case_dirs(list(GRID.cases)),
    shell:
        "granmix summarise {params.dirs} -o {output} > {log} 2>&1"
