# Calibration of C_1, C_2 (physics brief §7): periodic-chute runs -> per-bin table ->
# per-point fits and surfaces -> coefficient set and report.
#
#   snakemake calibrate --configfile workflow/config/calibration.yaml --cores 2
#
# The calibration file (workflow/schemas/calibration.schema.yaml) is the config itself
# when it has a `fit:` section, else the file named by `calibration:` in the config
# (default workflow/config/calibration.yaml). It is checked by
# granmix.studies.calibration.config.load_calibration, the same check as `granmix calibrate plan`.
# Outputs go to results/calibration/<name>/: runs/<case id>/ (one chute run directory
# per case, resumable like the heap runs), bins.csv (the raw per-bin measurements),
# costs.csv, <name>.yaml (the coefficient set) and report/ (report.md, fits.png).
#
# Run time for schedulers (granmix.scenes.cost.estimate_cost, the one cost model):
# particles x steps / 5e6 particle-steps/s (measured 5.5e6 per CPU-second for the chute
# on one rank), a factor 2 of margin, 5 minutes of start-up, rounded up to a minute.
#
# On a cluster each run is a submission, and so is the measurement, which reads the
# dumps of every run; the fit and the report take seconds and are local rules.

from granmix.studies.calibration.config import cases as calibration_cases, load_calibration, runtime_minutes

CALIBRATION_FILE = (
    None
    if "fit" in config
    else config.get("calibration", os.path.join(workflow.basedir, "workflow", "config", "calibration.yaml"))
)
CALIBRATION = warned_once(
    load_calibration,
    {k: v for k, v in config.items() if k != "calibration"} if CALIBRATION_FILE is None else CALIBRATION_FILE,
)
CALIBRATION_CONFIG = CALIBRATION_FILE or (workflow.configfiles[-1] if workflow.configfiles else "")
CALIBRATION_CASES = {c.id: c for c in calibration_cases(CALIBRATION)}
CALIBRATION_DIR = f"results/calibration/{CALIBRATION['name']}"


rule calibrate_simulate:
    output:
        f"{CALIBRATION_DIR}/runs/{{id}}/run.json",
    log:
        f"{CALIBRATION_DIR}/logs/simulate/{{id}}.log",
    conda:
        "../envs/granmix.yaml"
    threads: CALIBRATION["ranks"]
    resources:
        tasks=CALIBRATION["ranks"],
        mpi=CALIBRATION["mpi"],
        runtime=lambda wildcards, attempt: runtime_minutes(CALIBRATION_CASES[wildcards.id], attempt),
    params:
        config=CALIBRATION_CONFIG,
        runs=lambda wildcards, output: os.path.dirname(os.path.dirname(output[0])),
    shell:
        'granmix calibrate run {params.config} -w {params.runs} --case {wildcards.id} --mpi "{resources.mpi}" > {log} 2>&1'


rule calibrate_measure:
    input:
        expand(f"{CALIBRATION_DIR}/runs/{{id}}/run.json", id=sorted(CALIBRATION_CASES)),
    output:
        bins=f"{CALIBRATION_DIR}/bins.csv",
        costs=f"{CALIBRATION_DIR}/costs.csv",
    log:
        f"{CALIBRATION_DIR}/logs/measure.log",
    conda:
        "../envs/granmix.yaml"
    params:
        config=CALIBRATION_CONFIG,
        runs=lambda wildcards, output: os.path.join(os.path.dirname(output.bins), "runs"),
    shell:
        "granmix calibrate measure {params.config} -w {params.runs} -o {output.bins} --costs {output.costs} > {log} 2>&1"


rule calibrate_fit:
    input:
        bins=f"{CALIBRATION_DIR}/bins.csv",
        costs=f"{CALIBRATION_DIR}/costs.csv",
    output:
        coefficients=f"{CALIBRATION_DIR}/{CALIBRATION['name']}.yaml",
        fits=f"{CALIBRATION_DIR}/fits.csv",
    log:
        f"{CALIBRATION_DIR}/logs/fit.log",
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        config=CALIBRATION_CONFIG,
    shell:
        "granmix calibrate fit {params.config} {input.bins} --costs {input.costs} -o {output.coefficients} "
        "--fits {output.fits} > {log} 2>&1"


rule calibrate_report:
    input:
        bins=f"{CALIBRATION_DIR}/bins.csv",
        costs=f"{CALIBRATION_DIR}/costs.csv",
    output:
        md=f"{CALIBRATION_DIR}/report/report.md",
        png=report(
            f"{CALIBRATION_DIR}/report/fits.png", caption="../report/calibration-fits.rst", category="Calibration"
        ),
    log:
        f"{CALIBRATION_DIR}/logs/report.log",
    localrule: True
    conda:
        "../envs/granmix.yaml"
    params:
        config=CALIBRATION_CONFIG,
        dir=lambda wildcards, output: os.path.dirname(output.md),
    shell:
        "granmix calibrate report {params.config} {input.bins} --costs {input.costs} -o {params.dir} > {log} 2>&1"


rule calibrate:
    input:
        rules.calibrate_fit.output.coefficients,
        rules.calibrate_report.output.md,
