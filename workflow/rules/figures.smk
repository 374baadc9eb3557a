# Stage 5: figures from the measured cases (physics brief §6): per series the offset map
# (item 4: symbols by class, the model's c_l,eq = c_l curve when a coefficient set is
# configured) and the deposit profiles (item 3); snapshots of the chosen cases (item 2).
# Each figure depends only on its own cases, so asking for one figure runs only those.
# Every figure is written as PNG and PDF and registered in the report.
#
# On a cluster every figure is a local rule, drawn on the login node instead of queueing
# for a node: the maps and profiles plot small tables in seconds, and a snapshot renders
# one dump of one of the few chosen cases. A snapshot is not in its simulation's job
# group on purpose: a figure that fails (no off-screen OpenGL on the compute nodes, say)
# would fail the whole submission, and Snakemake would remove the run's and the
# analysis' outputs with it. `--groups snapshot=case` moves snapshots into the group
# where login nodes are too small to render (docs/cluster.md).


rule offset_map:
    input:
        cases=lambda wildcards: GRID.case_files(GRID.series_named(wildcards.series).ids, "case.json"),
        metrics=lambda wildcards: GRID.case_files(GRID.series_named(wildcards.series).ids, "metrics.json"),
        coefficients=GRID.coefficient_files(),
    output:
        png=report(
            "results/{grid}/figures/offset-map-{series}.png",
            caption="../report/offset-map.rst",
            category="Offset maps",
            subcategory="{series}",
        ),
        pdf=report(
            "results/{grid}/figures/offset-map-{series}.pdf",
            caption="../report/offset-map.rst",
            category="Offset maps",
            subcategory="{series}",
        ),
    log:
        "results/{grid}/logs/offset-map-{series}.log",
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        dirs=lambda wildcards: GRID.case_dirs(GRID.series_named(wildcards.series).ids),
        coefficients=GRID.coefficient_option() or "--coefficients none",
    shell:
        "granmix figure offset-map {params.dirs} {params.coefficients} -o {output.png} -o {output.pdf} > {log} 2>&1"


rule profiles:
    input:
        cases=lambda wildcards: GRID.case_files(GRID.series_named(wildcards.series).ids, "case.json"),
        profiles=lambda wildcards: GRID.case_files(GRID.series_named(wildcards.series).ids, "profile.csv"),
    output:
        png=report(
            "results/{grid}/figures/profiles-{series}.png",
            caption="../report/profiles.rst",
            category="Profiles",
            subcategory="{series}",
        ),
        pdf=report(
            "results/{grid}/figures/profiles-{series}.pdf",
            caption="../report/profiles.rst",
            category="Profiles",
            subcategory="{series}",
        ),
    log:
        "results/{grid}/logs/profiles-{series}.log",
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        dirs=lambda wildcards: GRID.case_dirs(GRID.series_named(wildcards.series).ids),
    shell:
        "granmix figure profiles {params.dirs} -o {output.png} -o {output.pdf} > {log} 2>&1"


rule snapshot:
    input:
        "results/{grid}/cases/{id}/run.json",
    output:
        png=report("results/{grid}/figures/snapshot-{id}.png", caption="../report/snapshot.rst", category="Snapshots"),
        pdf=report("results/{grid}/figures/snapshot-{id}.pdf", caption="../report/snapshot.rst", category="Snapshots"),
    log:
        "results/{grid}/logs/snapshot-{id}.log",
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        dir=lambda wildcards, input: os.path.dirname(input[0]),
    shell:
        "granmix figure snapshot {params.dir} -o {output.png} -o {output.pdf} > {log} 2>&1"


# Every figure of the grid, and so every case the figures need.
rule figures:
    input:
        GRID.figure_files(),
