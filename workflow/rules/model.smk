# Stage 4: the segregation model's own figure, the equilibrium map (physics brief §6
# item 1). It needs no simulation. Without a coefficient set in the grid file
# (`coefficients:`), the figure says so instead of drawing curves.


rule equilibrium_map:
    input:
        # The coefficient file, so that a new set redraws the map (nothing without one).
        GRID.coefficient_files(),
    output:
        png=report(
            "results/{grid}/figures/equilibrium-map.png", caption="../report/equilibrium-map.rst", category="Model"
        ),
        pdf=report(
            "results/{grid}/figures/equilibrium-map.pdf", caption="../report/equilibrium-map.rst", category="Model"
        ),
    log:
        "results/{grid}/logs/equilibrium-map.log",
    # Seconds of plotting: on a cluster it runs on the login node (docs/cluster.md).
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        coefficients=GRID.coefficient_option() or "--coefficients none",
        ranges=GRID.equilibrium_map_options(),
    shell:
        "granmix figure equilibrium-map {params.coefficients} {params.ranges} "
        "-o {output.png} -o {output.pdf} > {log} 2>&1"
