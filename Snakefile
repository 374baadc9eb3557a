# granmix workflow: a parameter grid -> cases -> LIGGGHTS runs -> deposit metrics ->
# grid table and figures (docs/workflow.md).
#
#   snakemake --cores 2                                          # the demo grid
#   snakemake --cores 2 --configfile workflow/config/paper.yaml  # another grid
#   snakemake --profile workflow/profiles/slurm --configfile ... # on a SLURM cluster
#   snakemake --report report.html                               # figures as a report
#
# The rules (workflow/rules/*.smk) only call the granmix command line; the logic lives in
# the granmix package. Options every run should have (keep going past a failed case,
# rerun incomplete jobs, show a failed job's log) come from the workflow profile
# profiles/default/config.yaml, which Snakemake reads by itself; docs/cluster.md covers
# SLURM.
import os
import shlex
import sys

from snakemake.utils import min_version

from granmix.core.schema import read_workflow_config
from granmix.grids.cases import load_grid

# The oldest Snakemake the workflow is tested against (the `workflow` extra of
# pyproject.toml asks for the same).
min_version("8.20")


# The report's front page (snakemake --report report.html): what the figures are.
report: "workflow/report/workflow.rst"


# Helpers of the Snakefile and the rule files: warned_once, which shows the warnings of
# loading a config once per workflow instead of once per parse.
include: "workflow/rules/common.smk"


# The demo grid is the default. It is read only when no --configfile is given, because
# Snakemake merges a --configfile into the workflow's configfile instead of replacing
# it, and fields of the demo grid would leak into the other grid. granmix reads it
# first, so that an empty file is refused naming it.
if not workflow.overwrite_configfiles:
    _DEMO_CONFIG = os.path.join(workflow.basedir, "workflow", "config", "demo.yaml")
    warned_once(read_workflow_config, [_DEMO_CONFIG])

    configfile: _DEMO_CONFIG


# Snakemake parses config files by YAML 1.1, where `t_c: 5e-4` is a string and a
# repeated key silently replaces the first. granmix re-reads the same files with its
# own reader (granmix.core.schema.read_workflow_config: YAML 1.2 numbers, duplicate
# keys refused naming both lines, a file that names no field refused naming it), adds
# the --config KEY=VALUE pairs on top as Snakemake does, and the workflow uses that:
# the values `granmix cases GRID.yaml` and `granmix calibrate plan` see. (A config file
# that is empty or only comments is refused by Snakemake itself, before this file is
# read, with a message that names no file: snakemake/snakemake#2439.)
config.clear()
config.update(
    warned_once(
        read_workflow_config,
        workflow.configfiles,
        getattr(getattr(workflow, "config_settings", None), "config", None),
    )
)


# The rules call the `granmix` command. Where none is on PATH, use the one installed
# next to the Python that runs Snakemake (`make demo` runs .venv/bin/snakemake without
# activating the venv); one already on PATH (an activated or a conda environment) wins.
shell.prefix(f'set -euo pipefail; export PATH="$PATH":{shlex.quote(os.path.dirname(sys.executable))}; ')


# Four kinds of config file, told apart by their top-level keys, each with its schema:
# a cost-accuracy study (`study:`, docs/accuracy.md; target `accuracy`), a calibration
# (`fit:`, docs/calibration.md; target `calibrate`), a sensitivity screen (`screen:`,
# docs/fidelity.md; target `sensitivity`), or a parameter grid (the default).
if "study" in config:

    include: "workflow/rules/accuracy.smk"

elif "fit" in config:

    include: "workflow/rules/calibrate.smk"

elif "screen" in config:

    include: "workflow/rules/sensitivity.smk"

else:
    # One schema, two doors: granmix.grids.cases.load_grid checks the grid against
    # workflow/schemas/grid.schema.yaml (the same check as `granmix cases GRID.yaml`) and
    # resolves every case's scene through the scene schema, so an unknown key, a value
    # out of range or a missing coefficient file stops the workflow here, before any job
    # starts, with a message naming the file and the field.
    GRID = warned_once(load_grid, config, label=", ".join(map(str, workflow.configfiles)) or "--config")
    # The grid workflow's targets (deposit metrics, offset maps, profiles) measure a heap's
    # deposit; a chute grid is measured by the calibration (`fit:` configs, target calibrate).
    if GRID.scene_type != "heap":
        raise ValueError(
            f"{GRID.source}: scene_type = {GRID.scene_type!r}: the grid workflow measures heap deposits "
            "(summary, offset maps); chute runs are measured by a calibration config (docs/calibration.md, "
            "`snakemake calibrate --configfile ...`)"
        )

    include: "workflow/rules/scenes.smk"
    include: "workflow/rules/simulate.smk"
    include: "workflow/rules/analyse.smk"
    include: "workflow/rules/model.smk"
    include: "workflow/rules/figures.smk"

    rule all:
        default_target: True
        input:
            expand("results/{grid}/summary.csv", grid=GRID.name),
            GRID.figure_files(),
