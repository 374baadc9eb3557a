# Stage 1: every case of the grid becomes a case directory, results/<grid>/cases/<id>/,
# holding case.json (the id and the resolved scene) and the rendered LIGGGHTS run
# directory (docs/run-directory.md). The id is a hash of the resolved scene
# (granmix.grids.cases.case_id), so a grid that grows keeps the directories of its old cases
# and Snakemake finds them done. The paths and the input functions the rules use are
# methods of granmix.grids.cases.Grid, where they are tested.
import re


wildcard_constraints:
    grid=re.escape(GRID.name),
    id="[0-9a-f]{10}",
    series="[A-Za-z0-9_.-]+",


rule case:
    output:
        case="results/{grid}/cases/{id}/case.json",
        scene="results/{grid}/cases/{id}/scene.json",
    log:
        "results/{grid}/logs/case/{id}.log",
    # Rendering a run directory takes a second: on a cluster it runs on the login node
    # instead of queueing for a node (docs/cluster.md).
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        # The resolved scene itself (canonical JSON), a function of the id alone: however
        # the grid file spells a case, the job's parameters, and so Snakemake's rerun
        # decision, stay the same.
        scene=lambda wildcards: GRID.case(wildcards.id).scene_json(),
        dir=lambda wildcards, output: os.path.dirname(output.case),
        scene_type=GRID.scene_type,
    shell:
        "granmix case {params.scene:q} --scene-type {params.scene_type} --id {wildcards.id} -o {params.dir} > {log} 2>&1"
